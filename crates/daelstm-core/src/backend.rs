//! Where models run. burn 0.22 picks its backend at run time through the `Device`, so every model
//! and training loop in this crate is the same code on every backend; only the device differs.
//! The CPU backend (flex) is always built; GPU backends are cargo features (`wgpu`, `cuda`).

use std::fmt;
use std::str::FromStr;

use burn::prelude::Device;

use crate::error::{Error, Result};

/// A burn backend that models can run on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Backend {
    /// burn's pure-Rust CPU backend, with threads and SIMD.
    #[default]
    Flex,
    /// Any GPU through wgpu (Vulkan, Metal, DirectX 12); needs the `wgpu` feature.
    Wgpu,
    /// NVIDIA GPUs through CUDA; needs the `cuda` feature (and a CUDA driver at run time).
    Cuda,
}

impl Backend {
    /// Every backend, built in or not.
    pub const ALL: [Backend; 3] = [Backend::Flex, Backend::Wgpu, Backend::Cuda];

    /// Whether this build of daelstm includes the backend.
    pub fn is_built(self) -> bool {
        match self {
            Backend::Flex => true,
            Backend::Wgpu => cfg!(feature = "wgpu"),
            Backend::Cuda => cfg!(feature = "cuda"),
        }
    }

    /// The backend's default device (inference only; call `.autodiff()` on it to train).
    pub fn device(self) -> Result<Device> {
        match self {
            Backend::Flex => Ok(Device::flex()),
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(feature = "cuda")]
            Backend::Cuda => Ok(Device::cuda(0usize)),
            #[allow(unreachable_patterns)]
            other => Err(Error::invalid(
                "--backend",
                format!(
                    "this daelstm was built without the `{other}` backend: rebuild with \
                     `cargo build --release --features {other}`"
                ),
            )),
        }
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(match self {
            Backend::Flex => "flex",
            Backend::Wgpu => "wgpu",
            Backend::Cuda => "cuda",
        })
    }
}

impl FromStr for Backend {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Backend::ALL
            .into_iter()
            .find(|b| b.to_string() == s)
            .ok_or_else(|| {
                Error::invalid("--backend", format!("`{s}` is not one of flex, wgpu, cuda"))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unbuilt_backends_say_how_to_build_them() {
        for b in Backend::ALL {
            assert_eq!(b.to_string().parse::<Backend>().unwrap(), b);
            match b.device() {
                Ok(_) => assert!(b.is_built()),
                Err(e) => {
                    assert!(!b.is_built());
                    assert!(e.to_string().contains(&format!("--features {b}")), "{e}");
                }
            }
        }
        assert!("tpu".parse::<Backend>().is_err());
    }
}
