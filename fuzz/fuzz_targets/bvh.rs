//! The BVH reader on arbitrary bytes: it must return a named error or a motion, never panic, hang
//! or allocate beyond what the input holds. bvh_anim (the independent reader the tests compare
//! against) then reads every input ours accepted: its panics are caught, since they are its own
//! (see io/bvh.rs), but where both read a file they must agree on its frames.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(ours) = daelstm_core::io::bvh::parse_bvh(data, Path::new("fuzz.bvh")) else {
        return;
    };
    // Only files we accept: their frame counts are checked, so bvh_anim's reservations (which
    // trust the `Frames:` line) stay within the input's size.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let theirs = std::panic::catch_unwind(|| bvh_anim::from_bytes(data).ok());
    std::panic::set_hook(hook);
    if let Ok(Some(theirs)) = theirs {
        assert_eq!(
            theirs.num_frames(),
            ours.num_frames(),
            "frame counts differ"
        );
    }
});
