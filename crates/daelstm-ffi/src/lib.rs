//! The C ABI of the daelstm predictor, for engines not written in Rust (Unity, Unreal, Godot,
//! C++). `include/daelstm.h` is generated from this file by cbindgen.
//!
//! Load a run folder once, seed a predictor from frames or a BVH file, then step it once per
//! frame and read each joint's local rotation and the root's position. Models and predictors
//! are integer handles into a table, never pointers: a freed or made-up handle is an error, not
//! undefined behaviour. Every function returns a [`DaelstmStatus`]; on an error,
//! [`daelstm_last_error`] says what went wrong. No panic crosses the boundary.

use std::cell::RefCell;
use std::collections::HashMap;
use std::ffi::{CStr, CString, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, Mutex, MutexGuard};

use daelstm_core::io::bvh::load_bvh;
use daelstm_core::predict::drive::{Course, Script};
use daelstm_core::predict::predictor::{Model, Predictor};
use ndarray::{ArrayView2, s};

/// What a call did.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DaelstmStatus {
    /// It worked.
    Ok = 0,
    /// A pointer argument was null.
    NullPointer = 1,
    /// An argument was out of range or a buffer had the wrong length.
    InvalidArgument = 2,
    /// The handle names no live model or predictor: never made, or already freed.
    UnknownHandle = 3,
    /// A file could not be read or parsed: a run folder, a BVH seed.
    LoadFailed = 4,
    /// A bug inside the library, caught before it could cross into the caller.
    Internal = 5,
}

/// A loaded model; 0 is none.
pub type DaelstmModel = u64;

/// A predictor stepping one character or a crowd from their seeds; 0 is none.
pub type DaelstmPredictor = u64;

/// What an engine needs to know of a model to size its buffers.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct DaelstmModelInfo {
    /// Joints of the skeleton: a step writes `4 * joints` rotation values.
    pub joints: usize,
    /// Channels of one full frame, in the skeleton's file order and units.
    pub channels: usize,
    /// Frames per second: one step is one frame at this rate.
    pub fps: f64,
}

struct ModelSlot {
    model: Arc<Model>,
    /// Joint names, kept alive for [`daelstm_model_joint_name`].
    names: Vec<CString>,
}

#[derive(Default)]
struct Table {
    next: u64,
    models: HashMap<u64, ModelSlot>,
    predictors: HashMap<u64, Arc<Mutex<Steered>>>,
}

/// A predictor, and the course that steers the characters asked to follow a heading.
struct Steered {
    predictor: Predictor<'static>,
    course: Option<Course>,
}

impl std::ops::Deref for Steered {
    type Target = Predictor<'static>;
    fn deref(&self) -> &Self::Target {
        &self.predictor
    }
}

impl std::ops::DerefMut for Steered {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.predictor
    }
}

static TABLE: Mutex<Option<Table>> = Mutex::new(None);

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// An error on its way back to the caller: the status and the message to keep.
struct Failure(DaelstmStatus, String);

type Outcome = Result<(), Failure>;

fn fail(status: DaelstmStatus, message: impl Into<String>) -> Failure {
    Failure(status, message.into())
}

/// A call the library refused, as `DAELSTM_INVALID_ARGUMENT` with its message.
fn refused(e: daelstm_core::Error) -> Failure {
    fail(DaelstmStatus::InvalidArgument, e.to_string())
}

fn table() -> MutexGuard<'static, Option<Table>> {
    // A panic while the lock was held poisons it; the table itself is still whole.
    TABLE.lock().unwrap_or_else(|p| p.into_inner())
}

fn with_table<T>(f: impl FnOnce(&mut Table) -> T) -> T {
    f(table().get_or_insert_with(Table::default))
}

/// Runs `body`, keeps its message for [`daelstm_last_error`], and catches any panic.
fn guarded(body: impl FnOnce() -> Outcome) -> DaelstmStatus {
    let (status, message) = match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => (DaelstmStatus::Ok, String::new()),
        Ok(Err(Failure(status, message))) => (status, message),
        Err(_) => (
            DaelstmStatus::Internal,
            "internal error (a panic inside daelstm); please report it".into(),
        ),
    };
    let message = CString::new(message.replace('\0', " ")).unwrap_or_default();
    LAST_ERROR.with(|e| *e.borrow_mut() = message);
    status
}

fn non_null<T>(p: *const T, what: &str) -> Result<(), Failure> {
    if p.is_null() {
        Err(fail(DaelstmStatus::NullPointer, format!("{what} is null")))
    } else {
        Ok(())
    }
}

/// # Safety
/// `p` is null (refused) or a NUL-terminated string.
unsafe fn text(p: *const c_char, what: &str) -> Result<String, Failure> {
    non_null(p, what)?;
    // SAFETY: the caller passes a NUL-terminated string.
    let s = unsafe { CStr::from_ptr(p) };
    s.to_str().map(str::to_owned).map_err(|_| {
        fail(
            DaelstmStatus::InvalidArgument,
            format!("{what} is not UTF-8"),
        )
    })
}

/// Refuses a character index past the predictor's crowd.
fn one_of(character: usize, characters: usize) -> Result<(), Failure> {
    if character < characters {
        return Ok(());
    }
    let why = format!("character {character}: the predictor has {characters}");
    Err(fail(DaelstmStatus::InvalidArgument, why))
}

/// The error for a handle the table does not hold.
fn unknown(what: &str, handle: u64) -> Failure {
    fail(DaelstmStatus::UnknownHandle, format!("no {what} {handle}"))
}

impl Table {
    /// A handle never given out before.
    fn new_handle(&mut self) -> u64 {
        self.next += 1;
        self.next
    }
}

fn model(handle: DaelstmModel) -> Result<Arc<Model>, Failure> {
    with_table(|t| t.models.get(&handle).map(|m| m.model.clone()))
        .ok_or_else(|| unknown("model", handle))
}

fn predictor(handle: DaelstmPredictor) -> Result<Arc<Mutex<Steered>>, Failure> {
    with_table(|t| t.predictors.get(&handle).cloned()).ok_or_else(|| unknown("predictor", handle))
}

/// `p` locked; a lock poisoned by a caught panic is taken over, as [`table`] does.
fn lock(p: &Mutex<Steered>) -> MutexGuard<'_, Steered> {
    p.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `body` on the predictor behind `handle`, locked, once `character` is one of its own.
fn with_character<T>(
    handle: DaelstmPredictor,
    character: usize,
    body: impl FnOnce(&mut Steered) -> Result<T, Failure>,
) -> Result<T, Failure> {
    let p = predictor(handle)?;
    let mut p = lock(&p);
    one_of(character, p.batch())?;
    body(&mut p)
}

fn insert_predictor(p: Predictor<'static>, out: *mut DaelstmPredictor) {
    let handle = with_table(|t| {
        let handle = t.new_handle();
        let steered = Steered {
            predictor: p,
            course: None,
        };
        t.predictors.insert(handle, Arc::new(Mutex::new(steered)));
        handle
    });
    // SAFETY: checked non-null by the caller of this function.
    unsafe { *out = handle };
}

/// The message of the last call on this thread that failed (empty after one that worked).
/// Valid until the thread's next daelstm call.
#[unsafe(no_mangle)]
pub extern "C" fn daelstm_last_error() -> *const c_char {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// Loads the run folder at `path` (`daelstm train` or `daelstm export` made it) into `*out`.
///
/// # Safety
/// `path` is a NUL-terminated string; `out` points to writable memory.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_model_load(
    path: *const c_char,
    out: *mut DaelstmModel,
) -> DaelstmStatus {
    guarded(|| {
        non_null(out, "out")?;
        // SAFETY: as the caller promises.
        let path = unsafe { text(path, "path") }?;
        let model = Model::load(&path)
            .map_err(|e| fail(DaelstmStatus::LoadFailed, format!("{path}: {e}")))?;
        let names = model
            .skeleton()
            .joints()
            .iter()
            .map(|j| CString::new(j.name.replace('\0', " ")).unwrap_or_default())
            .collect();
        let handle = with_table(|t| {
            let handle = t.new_handle();
            let slot = ModelSlot {
                model: Arc::new(model),
                names,
            };
            t.models.insert(handle, slot);
            handle
        });
        // SAFETY: checked non-null above.
        unsafe { *out = handle };
        Ok(())
    })
}

/// The sizes and rate of `model`, into `*out`.
///
/// # Safety
/// `out` points to writable memory.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_model_info(
    model_handle: DaelstmModel,
    out: *mut DaelstmModelInfo,
) -> DaelstmStatus {
    guarded(|| {
        non_null(out, "out")?;
        let m = model(model_handle)?;
        let info = DaelstmModelInfo {
            joints: m.skeleton().len(),
            channels: m.skeleton().num_channels(),
            fps: m.fps(),
        };
        // SAFETY: checked non-null above.
        unsafe { *out = info };
        Ok(())
    })
}

/// The name of joint `joint` (skeleton order, from 0) into `*out`; it lives as long as the model.
///
/// # Safety
/// `out` points to writable memory.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_model_joint_name(
    model_handle: DaelstmModel,
    joint: usize,
    out: *mut *const c_char,
) -> DaelstmStatus {
    guarded(|| {
        non_null(out, "out")?;
        let name = with_table(|t| {
            let slot = t
                .models
                .get(&model_handle)
                .ok_or_else(|| unknown("model", model_handle))?;
            let n = slot.names.len();
            slot.names.get(joint).map(|c| c.as_ptr()).ok_or_else(|| {
                let why = format!(
                    "joint {joint}: the skeleton has {n} (0 to {})",
                    n.max(1) - 1
                );
                fail(DaelstmStatus::InvalidArgument, why)
            })
        })?;
        // SAFETY: checked non-null above.
        unsafe { *out = name };
        Ok(())
    })
}

/// Frees `model`. Predictors made from it keep working until they are freed.
#[unsafe(no_mangle)]
pub extern "C" fn daelstm_model_free(model_handle: DaelstmModel) -> DaelstmStatus {
    guarded(|| {
        with_table(|t| t.models.remove(&model_handle))
            .map(|_| ())
            .ok_or_else(|| unknown("model", model_handle))
    })
}

/// A predictor for `characters` characters (a crowd advanced together for the price of wider
/// matrix products), each seeded with `seed_frames` full frames, into `*out`. `frames` holds
/// `characters * seed_frames * channels` values: character after character, frame after frame,
/// in the model's channel order, units and rate.
///
/// # Safety
/// `frames` points to `frames_len` readable values; `out` points to writable memory.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_predictor_new(
    model_handle: DaelstmModel,
    frames: *const f64,
    frames_len: usize,
    characters: usize,
    seed_frames: usize,
    out: *mut DaelstmPredictor,
) -> DaelstmStatus {
    guarded(|| {
        non_null(frames, "frames")?;
        non_null(out, "out")?;
        let m = model(model_handle)?;
        let channels = m.skeleton().num_channels();
        let per_character = seed_frames * channels;
        if characters == 0 || seed_frames == 0 || frames_len != characters * per_character {
            return Err(fail(
                DaelstmStatus::InvalidArgument,
                format!(
                    "frames_len is {frames_len}: {characters} characters of {seed_frames} seed \
                     frames of {channels} channels are {} values, and each needs a frame",
                    characters * per_character
                ),
            ));
        }
        // SAFETY: the caller passes `frames_len` readable values.
        let values = unsafe { std::slice::from_raw_parts(frames, frames_len) };
        let seeds = values
            .chunks_exact(per_character)
            .map(|c| ArrayView2::from_shape((seed_frames, channels), c))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| fail(DaelstmStatus::InvalidArgument, e.to_string()))?;
        let p = Predictor::shared(m, &seeds).map_err(refused)?;
        insert_predictor(p, out);
        Ok(())
    })
}

/// The number of characters `predictor` advances, into `*out`.
///
/// # Safety
/// `out` points to writable memory.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_predictor_characters(
    predictor_handle: DaelstmPredictor,
    out: *mut usize,
) -> DaelstmStatus {
    guarded(|| {
        non_null(out, "out")?;
        let p = predictor(predictor_handle)?;
        let n = lock(&p).batch();
        // SAFETY: checked non-null above.
        unsafe { *out = n };
        Ok(())
    })
}

/// A predictor seeded with the last `seed_frames` frames of the BVH file at `path`, resampled to
/// the model's rate, into `*out`. The file must have the model's skeleton.
///
/// # Safety
/// `path` is a NUL-terminated string; `out` points to writable memory.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_predictor_from_bvh(
    model_handle: DaelstmModel,
    path: *const c_char,
    seed_frames: usize,
    out: *mut DaelstmPredictor,
) -> DaelstmStatus {
    guarded(|| {
        non_null(out, "out")?;
        // SAFETY: as the caller promises.
        let path = unsafe { text(path, "path") }?;
        let m = model(model_handle)?;
        let load = |e: daelstm_core::Error| fail(DaelstmStatus::LoadFailed, format!("{path}: {e}"));
        let clip = load_bvh(&path)
            .map_err(load)?
            .resample(m.fps())
            .map_err(load)?;
        if let Some(why) = m.skeleton().layout_difference(&clip.skeleton) {
            let why = format!("{path}: another skeleton than the model's ({why})");
            return Err(fail(DaelstmStatus::InvalidArgument, why));
        }
        let n = clip.num_frames();
        if seed_frames == 0 || seed_frames > n {
            let why =
                format!("seed_frames is {seed_frames}: {path} has {n} frames at the model's rate");
            return Err(fail(DaelstmStatus::InvalidArgument, why));
        }
        let seed = clip.frames.slice(s![n - seed_frames.., ..]);
        let p = Predictor::shared(m, &[seed]).map_err(refused)?;
        insert_predictor(p, out);
        Ok(())
    })
}

/// Advances every character of `predictor` by one frame. Writes each joint's rotation relative
/// to its parent as a quaternion `x, y, z, w` into `rotations` (`characters * 4 * joints`
/// values, character after character) and each root's position into `roots` (`characters * 3`).
/// Either may be null to skip it.
///
/// # Safety
/// Non-null `rotations` and `roots` point to `rotations_len` and `roots_len` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_predictor_step(
    predictor_handle: DaelstmPredictor,
    rotations: *mut f32,
    rotations_len: usize,
    roots: *mut f32,
    roots_len: usize,
) -> DaelstmStatus {
    guarded(|| {
        let p = predictor(predictor_handle)?;
        let mut p = lock(&p);
        let (characters, joints) = (p.batch(), p.model().skeleton().len());
        let check = |given: *mut f32, len: usize, what: &str, each: usize| {
            if given.is_null() || len == characters * each {
                return Ok(());
            }
            let why = format!(
                "{what}_len is {len}: {characters} characters need {}",
                characters * each
            );
            Err(fail(DaelstmStatus::InvalidArgument, why))
        };
        check(rotations, rotations_len, "rotations", 4 * joints)?;
        check(roots, roots_len, "roots", 3)?;
        // SAFETY: non-null outputs hold the lengths the caller passes, checked above.
        let mut rotations = (!rotations.is_null())
            .then(|| unsafe { std::slice::from_raw_parts_mut(rotations, rotations_len) });
        let mut roots =
            (!roots.is_null()).then(|| unsafe { std::slice::from_raw_parts_mut(roots, roots_len) });
        let Steered { predictor, course } = &mut *p;
        if let Some(course) = course {
            course
                .steer(predictor, 0.0)
                .map_err(|e| fail(DaelstmStatus::Internal, e.to_string()))?;
        }
        p.advance();
        for c in 0..characters {
            let pose = p.pose(c);
            if let Some(out) = rotations.as_deref_mut() {
                let out = &mut out[c * 4 * joints..(c + 1) * 4 * joints];
                for (o, q) in out.chunks_exact_mut(4).zip(pose.rotations) {
                    o.copy_from_slice(&q.to_array());
                }
            }
            if let Some(out) = roots.as_deref_mut() {
                out[c * 3..(c + 1) * 3].copy_from_slice(&pose.root.to_array());
            }
        }
        Ok(())
    })
}

/// The full frame of `character`'s last step (every channel, in the skeleton's file order and
/// units; zeros before the first step) into `frame` (`channels` values): what a BVH file of the
/// prediction holds.
///
/// # Safety
/// `frame` points to `frame_len` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_predictor_frame(
    predictor_handle: DaelstmPredictor,
    character: usize,
    frame: *mut f64,
    frame_len: usize,
) -> DaelstmStatus {
    guarded(|| {
        non_null(frame, "frame")?;
        let p = predictor(predictor_handle)?;
        let p = lock(&p);
        let (characters, channels) = (p.batch(), p.model().skeleton().num_channels());
        one_of(character, characters)?;
        if frame_len != channels {
            let why = format!("frame_len is {frame_len}: a frame has {channels} channels");
            return Err(fail(DaelstmStatus::InvalidArgument, why));
        }
        // SAFETY: the caller passes `frame_len` writable values, checked above.
        let out = unsafe { std::slice::from_raw_parts_mut(frame, frame_len) };
        out.copy_from_slice(p.pose(character).frame);
        Ok(())
    })
}

/// A heading and a speed as the steering calls take them: finite, the speed not negative.
fn heading_and_speed(heading: f64, speed: f64) -> Result<(), Failure> {
    if heading.is_finite() && speed.is_finite() && speed >= 0.0 {
        return Ok(());
    }
    let why = format!("heading {heading} and speed {speed}: finite, the speed >= 0");
    Err(fail(DaelstmStatus::InvalidArgument, why))
}

/// Asks `character` of a steerable model (`daelstm train --control heading,speed`) to turn to
/// `heading` radians from its current facing (positive turns left) and to move at `speed` m/s,
/// from its next step on. Without a call it goes on as the model predicts itself. A model
/// trained without controls gives `DAELSTM_INVALID_ARGUMENT`.
#[unsafe(no_mangle)]
pub extern "C" fn daelstm_predictor_steer(
    predictor_handle: DaelstmPredictor,
    character: usize,
    heading: f64,
    speed: f64,
) -> DaelstmStatus {
    guarded(|| {
        with_character(predictor_handle, character, |p| {
            heading_and_speed(heading, speed)?;
            let control = daelstm_core::steering::Control { heading, speed };
            p.steer(character, control).map_err(refused)?;
            if let Some(course) = &mut p.course {
                course.let_go(character);
            }
            Ok(())
        })
    })
}

/// Asks `character` of a steerable model to face `heading` and walk `speed` m/s from its next
/// step on, until the next call: `heading` is in radians about the vertical, as
/// `daelstm_predictor_facing` reads it. Each step then steers it there as `daelstm drive` does:
/// it turns, warps and paces the character itself. `daelstm_predictor_steer` lets it go again.
/// Other models give `DAELSTM_INVALID_ARGUMENT`, as do a heading or speed not finite, or a
/// negative speed.
#[unsafe(no_mangle)]
pub extern "C" fn daelstm_predictor_follow(
    predictor_handle: DaelstmPredictor,
    character: usize,
    heading: f64,
    speed: f64,
) -> DaelstmStatus {
    guarded(|| {
        with_character(predictor_handle, character, |p| {
            heading_and_speed(heading, speed)?;
            let Steered { predictor, course } = p;
            if course.is_none() {
                // One command a character, so that following another heading allocates nothing.
                let straight = Script::built_in("straight", 1.0).expect("a built-in script");
                let mut made =
                    Course::new(predictor, vec![straight; predictor.batch()]).map_err(refused)?;
                (0..predictor.batch()).for_each(|i| made.let_go(i));
                *course = Some(made);
            }
            course
                .as_mut()
                .expect("made above")
                .follow(character, heading, speed);
            Ok(())
        })
    })
}

/// Plays `character` at `rate` model frames per `daelstm_predictor_step`, from 0.25 to 2: an
/// engine matches a walk to the speed it asks by playing it faster or slower, its poses read
/// between model frames. A character that follows a heading (`daelstm_predictor_follow`) is
/// paced by it instead. The S-RNN, and a rate out of range, give `DAELSTM_INVALID_ARGUMENT`.
#[unsafe(no_mangle)]
pub extern "C" fn daelstm_predictor_pace(
    predictor_handle: DaelstmPredictor,
    character: usize,
    rate: f64,
) -> DaelstmStatus {
    guarded(|| {
        with_character(predictor_handle, character, |p| {
            p.pace(character, rate).map_err(refused)
        })
    })
}

/// Turns `character` of a steerable model by `radians` about the vertical from its next step
/// on, about where it stands: an engine warps a character whose walk turns too slowly this way.
/// Other models, and a value that is not finite, give `DAELSTM_INVALID_ARGUMENT`.
#[unsafe(no_mangle)]
pub extern "C" fn daelstm_predictor_turn(
    predictor_handle: DaelstmPredictor,
    character: usize,
    radians: f64,
) -> DaelstmStatus {
    guarded(|| {
        with_character(predictor_handle, character, |p| {
            if !radians.is_finite() {
                let why = format!("a turn of {radians} radians: it must be finite");
                return Err(fail(DaelstmStatus::InvalidArgument, why));
            }
            p.turn(character, radians).map_err(refused)
        })
    })
}

/// Where `character` of a steerable model faces after its last step, in radians about the
/// vertical (not wrapped), into `*facing`, and its body root's x and z on the floor into
/// `xz` (2 values).
///
/// # Safety
/// `facing` points to a writable value and `xz` to 2.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_predictor_facing(
    predictor_handle: DaelstmPredictor,
    character: usize,
    facing: *mut f64,
    xz: *mut f64,
) -> DaelstmStatus {
    guarded(|| {
        non_null(facing, "facing")?;
        non_null(xz, "xz")?;
        let facing_now = with_character(predictor_handle, character, |p| Ok(p.facing(character)))?;
        let Some((f, at)) = facing_now else {
            let why = "this model was trained without controls".to_string();
            return Err(fail(DaelstmStatus::InvalidArgument, why));
        };
        // SAFETY: checked non-null above; the caller passes 1 and 2 writable values.
        unsafe {
            *facing = f;
            *xz = at.x;
            *xz.add(1) = at.z;
        }
        Ok(())
    })
}

/// Each joint's translation from its parent in `character`'s last step (its position channels,
/// or its offset; zeros before the first step) into `translations` (`3 * joints` values). A rig
/// whose hips travel below a static root (Bandai-Namco, iClone) moves them here, not in `roots`.
///
/// # Safety
/// `translations` points to `translations_len` writable values.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn daelstm_predictor_translations(
    predictor_handle: DaelstmPredictor,
    character: usize,
    translations: *mut f32,
    translations_len: usize,
) -> DaelstmStatus {
    guarded(|| {
        non_null(translations, "translations")?;
        let p = predictor(predictor_handle)?;
        let p = lock(&p);
        let (characters, joints) = (p.batch(), p.model().skeleton().len());
        one_of(character, characters)?;
        if translations_len != 3 * joints {
            let why = format!(
                "translations_len is {translations_len}: {joints} joints need {}",
                3 * joints
            );
            return Err(fail(DaelstmStatus::InvalidArgument, why));
        }
        // SAFETY: the caller passes `translations_len` writable values, checked above.
        let out = unsafe { std::slice::from_raw_parts_mut(translations, translations_len) };
        for (o, t) in out.chunks_exact_mut(3).zip(p.pose(character).translations) {
            o.copy_from_slice(&t.to_array());
        }
        Ok(())
    })
}

/// Frees `predictor`.
#[unsafe(no_mangle)]
pub extern "C" fn daelstm_predictor_free(predictor_handle: DaelstmPredictor) -> DaelstmStatus {
    guarded(|| {
        with_table(|t| t.predictors.remove(&predictor_handle))
            .map(|_| ())
            .ok_or_else(|| unknown("predictor", predictor_handle))
    })
}
