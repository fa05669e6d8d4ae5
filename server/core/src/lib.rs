//! # taskspace-core
//!
//! The planner of *Combining Motion Planning and Optimization for Flexible Robot Manipulation*
//! (Scholz & Stilman, 2010), corrected where the paper is wrong and faster where it was slow:
//! an objective over object poses ([`objective`], Sect. III-A), constraints checked along the
//! motion of every push ([`constraints`], Eq. 4), learned action models as forward simulators
//! ([`action_model`], Sect. III-B), and TASK_SPACE_RRT guided by DIRECTGD and RRT-CONNECT
//! ([`planner`], Sect. III-C, Fig. 4).
//!
//! The crate is pure: no async runtime, no RPC, no global state. Termination, randomness and
//! the observer of anytime results are passed in.

pub mod action_model;
pub mod constraints;
pub mod objective;
pub mod pose;
pub mod primitive;
pub mod scene;
pub mod shape;
pub mod table;
