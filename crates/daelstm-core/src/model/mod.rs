//! Models, as burn modules. Device-agnostic: the backend is the `Device` they are built on
//! (`Device::flex()` on the CPU), so a GPU backend is a feature flag away.

pub mod dae;
pub mod dae_lstm;
pub mod erd;
pub mod joint_dropout;
pub mod lstm;
