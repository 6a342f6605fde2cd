//! The assets stage (`nerfpush assets`): the Panda description and the YCB clamp fetched from
//! PyPI and checked ([`fetch`]), and for each object (cube, clamp, link6, link7) its object frame
//! and mass properties ([`frame`]), convex collision parts ([`collision`]), URDF and
//! `object.json` ([`objects`]); and [`ObjectInfo`], what the other stages read back.
pub mod collision;
mod error;
pub mod fetch;
pub mod frame;
pub mod info;
pub mod mesh;
pub mod objects;

pub use error::{Error, Result};
pub use info::{data_dir, object_dir, ObjectInfo};
pub use objects::{install, OBJECT_NAMES};
