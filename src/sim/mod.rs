//! Rigid-body simulation on Debian's ODE (double precision): safe RAII
//! wrappers ([`ode`]) and the robot models built on them.
//!
//! # Running episodes in parallel
//!
//! Debian's libode is configured without `ODE_EXT_mt_collisions` (see
//! `dGetConfiguration()`: `ODE ODE_EXT_trimesh ODE_EXT_opcode
//! ODE_OPC_new_collider ODE_EXT_threading ODE_THR_builtin_impl
//! ODE_double_precision`): the data collision detection caches lives in one
//! global set rather than per thread, so two threads must never run
//! collision detection at the same time. Everything else a world needs
//! (its bodies, joints and step memory) belongs to that world.
//!
//! Stepping has a global too: a world with no threading implementation of
//! its own steps through ODE's single default self-threaded one, and two
//! worlds stepping at once corrupt its job list (an `ODE INTERNAL ERROR` in
//! `ReleaseAJob`, reproduced by `tests/pendulum_physics.rs` before the fix).
//! So every [`ode::World`] allocates and owns its own self-threaded
//! implementation.
//!
//! vbo's choice: one [`ode::World`] per thread, never shared (`World` is
//! `Send` but not `Sync`), and no collision calls outside a process-wide
//! lock (`COLLISION` in [`collision`], taken inside every
//! `ContactWorld::collide`), so stepping runs fully in parallel. Each world
//! also gets its own self-threaded step implementation: ODE's built-in
//! default is one shared instance, and two threads stepping through it at
//! once abort inside ODE.
//! `dInitODE2` runs once per process ([`ode::init`], behind a `OnceLock`);
//! `dCloseODE` is deliberately never called, since a world may still be live
//! on another thread when `main` returns, and the OS reclaims the global data.
//!
//! The [`pendulum`] model has no geometry and never calls collision
//! detection, so its episodes run on one `World` per rayon worker with no
//! lock at all ([`pendulum::run_many`] does exactly that).

pub mod collision;
pub mod ode;
pub mod pendulum;
pub mod rigid;
pub mod ubot;
