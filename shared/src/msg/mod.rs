//! Every payload that crosses a process boundary.
//!
//! All types are `#[repr(C)]`, fixed-size, pointer-free and [`ZeroCopySend`], so
//! iceoryx2 can place them in shared memory. Bounded lists are a fixed array
//! plus a count, with accessors that return only the valid part (heapless'
//! containers are not `ZeroCopySend`, and the orphan rule forbids adding it).
//! Enumerations travel as `u32` codes and are decoded with `TryFrom`, so a
//! corrupt or foreign sender can never produce an invalid Rust enum.
//! Every type's size and alignment is asserted at compile time: a change to a
//! layout is a contract change and must bump the service version.
//!
//! [`ZeroCopySend`]: iceoryx2::prelude::ZeroCopySend

mod action;
mod camera;
mod clock;
mod geometry;
mod grasp_map;
mod motion;
mod refusal;
mod robot;
mod scene;
mod truth;

pub use action::*;
pub use camera::*;
pub use clock::*;
pub use geometry::*;
pub use grasp_map::*;
pub use motion::*;
pub use refusal::*;
pub use robot::*;
pub use scene::*;
pub use truth::*;

/// Declares a `u32`-coded message enum with `TryFrom<u32>` and `code()`.
macro_rules! wire_enum {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $code:literal),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $code),+
        }
        impl $name {
            /// The code sent on the wire.
            pub const fn code(self) -> u32 {
                self as u32
            }
        }
        impl TryFrom<u32> for $name {
            type Error = crate::Error;
            fn try_from(code: u32) -> crate::Result<Self> {
                match code {
                    $($code => Ok(Self::$variant),)+
                    _ => Err(crate::Error::UnknownCode { what: stringify!($name), code }),
                }
            }
        }
    };
}
pub(crate) use wire_enum;

/// Asserts a payload's size and alignment at compile time.
macro_rules! assert_layout {
    ($t:ty, size = $size:expr, align = $align:expr) => {
        const _: () = assert!(core::mem::size_of::<$t>() == $size);
        const _: () = assert!(core::mem::align_of::<$t>() == $align);
    };
}
pub(crate) use assert_layout;
