//! Safe RAII wrappers over ODE: a [`World`] owns every body and joint made
//! in it, handles ([`Body`], [`Hinge`]) are plain indices into it, and
//! `Drop` destroys the joints, the bodies and the world, so nothing leaks.

use std::ffi::CStr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use ode_sys as sys;

/// What can go wrong talking to ODE.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum SimError {
    #[error("ODE failed to initialize (dInitODE2 returned 0)")]
    Init,
    #[error("the ODE library loaded at run time is not double precision (dGetConfiguration: {0})")]
    NotDoublePrecision(String),
    #[error("ODE could not create a {0}")]
    Create(&'static str),
    #[error("ODE's step failed (out of memory for the step)")]
    Step,
    #[error("invalid simulation setting: {0}")]
    Invalid(String),
}

static INIT: OnceLock<Result<(), SimError>> = OnceLock::new();

/// Initializes ODE once per process and checks, at run time, that the
/// library actually loaded is double precision (the build only saw ode.pc).
pub fn init() -> Result<(), SimError> {
    INIT.get_or_init(|| {
        // SAFETY: dInitODE2 is called exactly once (OnceLock), before any
        // other ODE call of this process.
        if unsafe { sys::dInitODE2(0) } == 0 {
            return Err(SimError::Init);
        }
        // SAFETY: ODE is initialized; the token is a NUL-terminated literal.
        let double = unsafe { sys::dCheckConfiguration(c"ODE_double_precision".as_ptr()) };
        if double != 1 {
            return Err(SimError::NotDoublePrecision(configuration()));
        }
        // SAFETY: ODE is initialized. Without TLS this allocates the one
        // global data set; with TLS it would cover only this thread, which is
        // why the module docs forbid concurrent collision detection.
        if unsafe { sys::dAllocateODEDataForThread(sys::dAllocateMaskAll) } == 0 {
            return Err(SimError::Init);
        }
        Ok(())
    })
    .clone()
}

/// ODE's configuration string (`dGetConfiguration()`), e.g. for `--version`.
pub fn configuration() -> String {
    // SAFETY: dGetConfiguration returns a static NUL-terminated string.
    unsafe { CStr::from_ptr(sys::dGetConfiguration()) }
        .to_string_lossy()
        .into_owned()
}

/// A rigid body in a [`World`] (an index; only that world accepts it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Body {
    world: u64,
    index: usize,
}

/// A hinge joint in a [`World`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hinge {
    world: u64,
    index: usize,
}

/// The mass properties of a body: total mass and the inertia tensor about
/// its centre of mass (which is the body's position).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    pub mass: f64,
    /// I11, I22, I33, I12, I13, I23.
    pub inertia: [f64; 6],
}

impl MassProperties {
    /// A point-like mass: a tiny isotropic inertia keeps ODE's solver well
    /// posed while contributing nothing measurable to the dynamics.
    pub fn point(mass: f64) -> Self {
        let i = mass * 1e-9;
        Self {
            mass,
            inertia: [i, i, i, 0.0, 0.0, 0.0],
        }
    }

    /// A solid box of the given side lengths.
    pub fn cuboid(mass: f64, sides: [f64; 3]) -> Self {
        let [x, y, z] = sides.map(|s| s * s);
        let k = mass / 12.0;
        Self {
            mass,
            inertia: [k * (y + z), k * (x + z), k * (x + y), 0.0, 0.0, 0.0],
        }
    }
}

static NEXT_WORLD: AtomicU64 = AtomicU64::new(1);

/// An ODE world and everything in it.
#[derive(Debug)]
pub struct World {
    raw: sys::dWorldID,
    threading: sys::dThreadingImplementationID,
    serial: u64,
    bodies: Vec<sys::dBodyID>,
    hinges: Vec<sys::dJointID>,
}

// SAFETY: a world's bodies, joints, step memory and threading implementation
// (its own, see `World::new`) are reachable only through
// this value, so moving it to another thread moves all of its state; it is
// not `Sync`, so no two threads use one world at once (see the module docs
// of `sim` for the global collision data, which `World` never touches).
unsafe impl Send for World {}

impl World {
    /// An empty world with gravity `g` (m/s², pointing along −z).
    pub fn new(g: f64) -> Result<Self, SimError> {
        init()?;
        if !g.is_finite() {
            return Err(SimError::Invalid(format!("gravity {g} is not finite")));
        }
        // SAFETY: ODE is initialized.
        let raw = unsafe { sys::dWorldCreate() };
        if raw.is_null() {
            return Err(SimError::Create("world"));
        }
        // Without a threading implementation of its own, a world steps
        // through ODE's one global self-threaded job list, and two worlds
        // stepping at once on two threads corrupt it ("ODE INTERNAL ERROR 1:
        // assertion current_job->m_dependencies_count != 0 failed in
        // ReleaseAJob", seen with two rayon workers). So each world gets its
        // own, as threading_impl.h advises for worlds run in parallel.
        // SAFETY: ODE is initialized.
        let threading = unsafe { sys::dThreadingAllocateSelfThreadedImplementation() };
        if threading.is_null() {
            // SAFETY: raw is a live world, destroyed once, here.
            unsafe { sys::dWorldDestroy(raw) };
            return Err(SimError::Create("threading implementation"));
        }
        // SAFETY: raw is a live world; threading is a live built-in
        // implementation, whose functions table ODE owns; both outlive the
        // assignment (Drop unassigns before freeing).
        unsafe {
            let functions = sys::dThreadingImplementationGetFunctions(threading);
            sys::dWorldSetStepThreadingImplementation(raw, functions, threading);
            sys::dWorldSetGravity(raw, 0.0, 0.0, -g);
        }
        Ok(Self {
            raw,
            threading,
            serial: NEXT_WORLD.fetch_add(1, Ordering::Relaxed),
            bodies: Vec::new(),
            hinges: Vec::new(),
        })
    }

    /// Sets the global error reduction parameter: the fraction of a joint's
    /// position error corrected in the next step (ODE's default 0.2).
    pub fn set_erp(&mut self, erp: f64) -> Result<(), SimError> {
        if !(0.0..=1.0).contains(&erp) {
            return Err(SimError::Invalid(format!("ERP {erp} outside [0, 1]")));
        }
        // SAFETY: self.raw is a live world.
        unsafe { sys::dWorldSetERP(self.raw, erp) };
        Ok(())
    }

    /// Adds a body at `position` (its centre of mass), at rest.
    pub fn add_body(&mut self, mass: MassProperties, position: [f64; 3]) -> Result<Body, SimError> {
        if !mass.mass.is_finite() || mass.mass <= 0.0 || mass.inertia.iter().any(|v| !v.is_finite())
        {
            return Err(SimError::Invalid(format!("body mass {mass:?}")));
        }
        // SAFETY: self.raw is a live world.
        let raw = unsafe { sys::dBodyCreate(self.raw) };
        if raw.is_null() {
            return Err(SimError::Create("body"));
        }
        let mut m = sys::dMass::default();
        let [i11, i22, i33, i12, i13, i23] = mass.inertia;
        // SAFETY: m is a valid dMass; raw is a live body of this world.
        unsafe {
            sys::dMassSetZero(&mut m);
            sys::dMassSetParameters(
                &mut m, mass.mass, 0.0, 0.0, 0.0, i11, i22, i33, i12, i13, i23,
            );
            sys::dBodySetMass(raw, &m);
            sys::dBodySetPosition(raw, position[0], position[1], position[2]);
        }
        self.bodies.push(raw);
        Ok(Body {
            world: self.serial,
            index: self.bodies.len() - 1,
        })
    }

    /// Adds a hinge between `body` and the static environment (or another
    /// body), through `anchor`, turning about `axis`.
    pub fn add_hinge(
        &mut self,
        body: Body,
        other: Option<Body>,
        anchor: [f64; 3],
        axis: [f64; 3],
    ) -> Result<Hinge, SimError> {
        let b1 = self.body_raw(body);
        let b2 = other.map_or(std::ptr::null_mut(), |b| self.body_raw(b));
        // SAFETY: self.raw is a live world; a null group is ODE's "no group".
        let raw = unsafe { sys::dJointCreateHinge(self.raw, std::ptr::null_mut()) };
        if raw.is_null() {
            return Err(SimError::Create("hinge"));
        }
        // SAFETY: raw, b1 (and b2 unless null, meaning the environment) are
        // live objects of this world.
        unsafe {
            sys::dJointAttach(raw, b1, b2);
            sys::dJointSetHingeAnchor(raw, anchor[0], anchor[1], anchor[2]);
            sys::dJointSetHingeAxis(raw, axis[0], axis[1], axis[2]);
        }
        self.hinges.push(raw);
        Ok(Hinge {
            world: self.serial,
            index: self.hinges.len() - 1,
        })
    }

    /// Advances the world by `dt` seconds (`dWorldStep`: the exact big-matrix
    /// LCP solver, first-order semi-implicit Euler in time).
    pub fn step(&mut self, dt: f64) -> Result<(), SimError> {
        if !dt.is_finite() || dt <= 0.0 {
            return Err(SimError::Invalid(format!("step size {dt}")));
        }
        // SAFETY: self.raw is a live world.
        if unsafe { sys::dWorldStep(self.raw, dt) } == 0 {
            return Err(SimError::Step);
        }
        Ok(())
    }

    /// Advances the world by `dt` seconds with `dWorldQuickStep`: the
    /// iterative (projected Gauss-Seidel, 20 iterations by default) solver,
    /// same time integration as [`World::step`]; faster for many joints,
    /// approximate in the constraint forces.
    pub fn quick_step(&mut self, dt: f64) -> Result<(), SimError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(SimError::Invalid(format!("step size {dt}")));
        }
        // SAFETY: self.raw is a live world.
        if unsafe { sys::dWorldQuickStep(self.raw, dt) } == 0 {
            return Err(SimError::Step);
        }
        Ok(())
    }

    /// Moves `body` to `position` with orientation `quaternion` (w, x, y, z;
    /// ODE normalizes it), e.g. to reset a model between episodes without
    /// rebuilding the world. Joints keep the reference they were set up
    /// with, so a hinge reads angle 0 again once its body is back in its
    /// original pose.
    pub fn set_pose(
        &mut self,
        body: Body,
        position: [f64; 3],
        quaternion: [f64; 4],
    ) -> Result<(), SimError> {
        if position.iter().chain(&quaternion).any(|v| !v.is_finite())
            || quaternion.iter().all(|&v| v == 0.0)
        {
            return Err(SimError::Invalid(format!(
                "pose {position:?} {quaternion:?}"
            )));
        }
        let raw = self.body_raw(body);
        // SAFETY: the body is live; `quaternion` is 4 readable reals, which
        // ODE copies (it reads a `dQuaternion`, i.e. `dReal[4]`).
        unsafe {
            sys::dBodySetPosition(raw, position[0], position[1], position[2]);
            sys::dBodySetQuaternion(raw, quaternion.as_ptr());
        }
        Ok(())
    }

    pub fn position(&self, body: Body) -> [f64; 3] {
        // SAFETY: the body is live; ODE returns a pointer to 3 (padded to 4)
        // reals owned by the body, copied before any further ODE call.
        unsafe { vec3(sys::dBodyGetPosition(self.body_raw(body))) }
    }

    pub fn linear_velocity(&self, body: Body) -> [f64; 3] {
        // SAFETY: as for `position`.
        unsafe { vec3(sys::dBodyGetLinearVel(self.body_raw(body))) }
    }

    pub fn angular_velocity(&self, body: Body) -> [f64; 3] {
        // SAFETY: as for `position`.
        unsafe { vec3(sys::dBodyGetAngularVel(self.body_raw(body))) }
    }

    pub fn set_linear_velocity(&mut self, body: Body, v: [f64; 3]) {
        // SAFETY: the body is live.
        unsafe { sys::dBodySetLinearVel(self.body_raw(body), v[0], v[1], v[2]) };
    }

    pub fn set_angular_velocity(&mut self, body: Body, w: [f64; 3]) {
        // SAFETY: the body is live.
        unsafe { sys::dBodySetAngularVel(self.body_raw(body), w[0], w[1], w[2]) };
    }

    /// The hinge angle (rad) relative to where it was when the joint was set
    /// up, and its rate (rad/s).
    pub fn hinge_angle(&self, hinge: Hinge) -> (f64, f64) {
        let raw = self.hinge_raw(hinge);
        // SAFETY: the joint is live.
        unsafe {
            (
                sys::dJointGetHingeAngle(raw),
                sys::dJointGetHingeAngleRate(raw),
            )
        }
    }

    /// Applies `torque` (N m) about the hinge axis for the next step.
    pub fn add_hinge_torque(&mut self, hinge: Hinge, torque: f64) {
        // SAFETY: the joint is live.
        unsafe { sys::dJointAddHingeTorque(self.hinge_raw(hinge), torque) };
    }

    fn body_raw(&self, body: Body) -> sys::dBodyID {
        assert_eq!(body.world, self.serial, "a body handle from another world");
        self.bodies[body.index]
    }

    fn hinge_raw(&self, hinge: Hinge) -> sys::dJointID {
        assert_eq!(
            hinge.world, self.serial,
            "a hinge handle from another world"
        );
        self.hinges[hinge.index]
    }
}

impl Drop for World {
    fn drop(&mut self) {
        // SAFETY: every pointer came from this world's create calls and is
        // destroyed exactly once, joints before bodies before the world; the
        // threading implementation is unassigned first and freed last, when
        // nothing refers to it.
        unsafe {
            for &j in &self.hinges {
                sys::dJointDestroy(j);
            }
            for &b in &self.bodies {
                sys::dBodyDestroy(b);
            }
            sys::dWorldSetStepThreadingImplementation(
                self.raw,
                std::ptr::null(),
                std::ptr::null_mut(),
            );
            sys::dWorldDestroy(self.raw);
            sys::dThreadingFreeImplementation(self.threading);
        }
    }
}

/// Copies a `dVector3` out of ODE.
///
/// # Safety
/// `p` must point to at least 3 readable reals (ODE's body vectors have 4).
unsafe fn vec3(p: *const f64) -> [f64; 3] {
    // SAFETY: guaranteed by the caller.
    unsafe { [*p, *p.add(1), *p.add(2)] }
}

/// Raw handles for the sibling wrapper modules ([`super::rigid`],
/// [`super::collision`]), which extend `World` without touching its fields.
impl World {
    pub(super) fn raw_world(&self) -> sys::dWorldID {
        self.raw
    }

    pub(super) fn raw_body(&self, body: Body) -> sys::dBodyID {
        self.body_raw(body)
    }

    pub(super) fn raw_hinge(&self, hinge: Hinge) -> sys::dJointID {
        self.hinge_raw(hinge)
    }
}
