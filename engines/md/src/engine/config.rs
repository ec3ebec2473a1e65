//! What the engine needs beyond the particles: [`MdConfig`], defined with
//! the scene in the core crate (built from its parts, or by
//! `Scene::md_config` outside this crate). The engine reads only its fields.
//!
//! ```
//! use hardsoft_md::{MdConfig, MdEngine};
//!
//! let tc = 0.05;
//! let config = MdConfig { contact_time: tc, restitution: 0.9, dt: tc / 50.0, clamp: false, max_overlap: 0.5, contact_stats: false };
//! let state = hardsoft_core::lattice::lattice_start::<3>(64, 0.25, 1);
//! let md = MdEngine::new(&state, config).unwrap();
//! assert_eq!(md.config(), &config);
//! ```

pub use hardsoft_core::MdConfig;
