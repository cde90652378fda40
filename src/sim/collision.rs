//! Collision geometry and contact joints: a [`ContactWorld`] owns a
//! [`World`], the geoms attached to its bodies (plus static ones such as the
//! ground plane) and one joint group for the contacts of the current step.
//!
//! # The process-wide collision lock
//!
//! Debian's libode keeps the data its colliders cache in one global set (no
//! `ODE_EXT_mt_collisions`, see [`super`]), so every `dCollide` in this
//! process runs while holding `COLLISION`, a `static Mutex<()>`. The lock is
//! taken inside [`ContactWorld::collide`] and released before it returns;
//! nothing else in vbo calls into ODE's collision code. Stepping worlds
//! (`dWorldStep`) needs no lock and runs in parallel.
//!
//! Pairs are tested explicitly with `dCollide` (a robot has a handful of
//! pairs that matter), not through a space and `dSpaceCollide`: there is no
//! near callback, so no Rust code ever runs inside ODE's collision code and
//! no panic can unwind through it.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use ode_sys as sys;

use super::ode::{Body, SimError, World};

/// Serializes all of the process's calls into ODE's collision code.
static COLLISION: Mutex<()> = Mutex::new(());

/// The largest number of contact points one pair reports per step.
const MAX_CONTACTS: usize = 8;

/// The shape of a geom, in its body's frame (or the world's, if static).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// The plane `n · p = d` (`n` need not be unit length; ODE normalizes).
    Plane {
        normal: [f64; 3],
        d: f64,
    },
    Sphere {
        radius: f64,
    },
    /// A box with the given side lengths along the body's axes.
    Cuboid {
        sides: [f64; 3],
    },
}

/// A geom in a [`ContactWorld`] (an index; only that world accepts it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Geom {
    owner: u64,
    index: usize,
}

static NEXT_OWNER: AtomicU64 = AtomicU64::new(1);

/// One point where two geoms touch (ODE's `dContactGeom`, minus its raw
/// geom pointers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactPoint {
    pub position: [f64; 3],
    /// Points from the second geom into the first.
    pub normal: [f64; 3],
    pub depth: f64,
    first: Geom,
    second: Geom,
}

/// How a contact behaves: Coulomb friction (ODE's friction pyramid scaled
/// by the normal force, `dContactApprox1`), a spring-damper normal made from
/// ODE's soft ERP/CFM, and optional force-dependent slip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// Coulomb friction coefficient, ≥ 0.
    pub mu: f64,
    /// Normal stiffness (N/m), > 0.
    pub stiffness: f64,
    /// Normal damping (N s/m), ≥ 0.
    pub damping: f64,
    /// Force-dependent slip in both friction directions (m/s per N), ≥ 0;
    /// zero turns it off.
    pub slip: f64,
}

impl Surface {
    fn check(&self) -> Result<(), SimError> {
        let ok = self.mu.is_finite()
            && self.mu >= 0.0
            && self.stiffness.is_finite()
            && self.stiffness > 0.0
            && self.damping.is_finite()
            && self.damping >= 0.0
            && self.slip.is_finite()
            && self.slip >= 0.0;
        if ok {
            Ok(())
        } else {
            Err(SimError::Invalid(format!("contact surface {self:?}")))
        }
    }

    /// The spring-damper as ODE's per-contact ERP and CFM for step `dt`
    /// (ODE user guide, "How to use ERP and CFM"):
    /// ERP = h k / (h k + c), CFM = 1 / (h k + c).
    fn erp_cfm(&self, dt: f64) -> (f64, f64) {
        let denom = dt * self.stiffness + self.damping;
        (dt * self.stiffness / denom, 1.0 / denom)
    }
}

/// A world with collision geometry and a contact joint group.
#[derive(Debug)]
pub struct ContactWorld {
    serial: u64,
    geoms: Vec<sys::dGeomID>,
    group: sys::dJointGroupID,
    world: World,
}

// SAFETY: the geoms and the joint group are reachable only through this
// value (as the world's bodies are, see `World`'s `Send`); ODE's global
// collision data is guarded by `COLLISION`.
unsafe impl Send for ContactWorld {}

impl ContactWorld {
    /// Takes ownership of `world` and gives it an empty contact group.
    pub fn new(world: World) -> Result<Self, SimError> {
        // SAFETY: ODE is initialized (a World exists); 0 is the default size.
        let group = unsafe { sys::dJointGroupCreate(0) };
        if group.is_null() {
            return Err(SimError::Create("joint group"));
        }
        Ok(Self {
            serial: NEXT_OWNER.fetch_add(1, Ordering::Relaxed),
            geoms: Vec::new(),
            group,
            world,
        })
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// Adds a geom of `shape`, attached to `body` at `offset` (in the body's
    /// frame) or, with `None`, static in the world at `offset`.
    pub fn add_geom(
        &mut self,
        shape: Shape,
        body: Option<Body>,
        offset: [f64; 3],
    ) -> Result<Geom, SimError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let valid = match shape {
            Shape::Plane { normal, d } => {
                d.is_finite()
                    && normal.iter().all(|v| v.is_finite())
                    && normal.iter().any(|&v| v != 0.0)
            }
            Shape::Sphere { radius } => positive(radius),
            Shape::Cuboid { sides } => sides.iter().all(|&s| positive(s)),
        } && offset.iter().all(|v| v.is_finite());
        if !valid || (matches!(shape, Shape::Plane { .. }) && body.is_some()) {
            return Err(SimError::Invalid(format!(
                "geom {shape:?} on {body:?} at {offset:?}"
            )));
        }
        let space = std::ptr::null_mut();
        // SAFETY: ODE is initialized; a null space means "in no space"; the
        // dimensions were checked above.
        let raw = unsafe {
            match shape {
                Shape::Plane { normal, d } => {
                    sys::dCreatePlane(space, normal[0], normal[1], normal[2], d)
                }
                Shape::Sphere { radius } => sys::dCreateSphere(space, radius),
                Shape::Cuboid { sides } => sys::dCreateBox(space, sides[0], sides[1], sides[2]),
            }
        };
        if raw.is_null() {
            return Err(SimError::Create("geom"));
        }
        self.geoms.push(raw);
        match body {
            Some(b) => {
                let rb = self.world.raw_body(b);
                // SAFETY: raw is a live placeable geom, rb a live body of the
                // owned world; the offset is set after the body.
                unsafe {
                    sys::dGeomSetBody(raw, rb);
                    sys::dGeomSetOffsetPosition(raw, offset[0], offset[1], offset[2]);
                }
            }
            None if !matches!(shape, Shape::Plane { .. }) => {
                // SAFETY: raw is a live placeable geom without a body.
                unsafe { sys::dGeomSetPosition(raw, offset[0], offset[1], offset[2]) };
            }
            None => {}
        }
        Ok(Geom {
            owner: self.serial,
            index: self.geoms.len() - 1,
        })
    }

    /// The points where `a` and `b` touch now (at most a few per pair),
    /// computed under the process-wide collision lock.
    pub fn collide(&self, a: Geom, b: Geom) -> Vec<ContactPoint> {
        let (ra, rb) = (self.geom_raw(a), self.geom_raw(b));
        let mut raw = [sys::dContactGeom::default(); MAX_CONTACTS];
        let n = {
            // A poisoned lock guards no data (it is `()`), so recover it.
            let _guard = COLLISION.lock().unwrap_or_else(|e| e.into_inner());
            // SAFETY: ra and rb are live geoms; the buffer holds MAX_CONTACTS
            // entries of `skip` = size_of::<dContactGeom>() bytes, and the low
            // 16 bits of the flags limit ODE to that many; the lock serializes
            // ODE's global collision data.
            unsafe {
                sys::dCollide(
                    ra,
                    rb,
                    MAX_CONTACTS as i32,
                    raw.as_mut_ptr(),
                    std::mem::size_of::<sys::dContactGeom>() as i32,
                )
            }
        };
        let n = usize::try_from(n).unwrap_or(0).min(MAX_CONTACTS);
        raw[..n]
            .iter()
            .map(|c| ContactPoint {
                position: [c.pos[0], c.pos[1], c.pos[2]],
                normal: [c.normal[0], c.normal[1], c.normal[2]],
                depth: c.depth,
                first: a,
                second: b,
            })
            .collect()
    }

    /// Adds a contact joint for `point` with `surface`, valid for the next
    /// step of length `dt` (cleared by [`ContactWorld::clear_contacts`]).
    pub fn add_contact(
        &mut self,
        point: &ContactPoint,
        surface: &Surface,
        dt: f64,
    ) -> Result<(), SimError> {
        surface.check()?;
        if !dt.is_finite() || dt <= 0.0 {
            return Err(SimError::Invalid(format!("contact step size {dt}")));
        }
        let (erp, cfm) = surface.erp_cfm(dt);
        let mut mode = sys::dContactApprox1 | sys::dContactSoftERP | sys::dContactSoftCFM;
        if surface.slip > 0.0 {
            mode |= sys::dContactSlip1 | sys::dContactSlip2;
        }
        let (g1, g2) = (self.geom_raw(point.first), self.geom_raw(point.second));
        let mut contact = sys::dContact {
            surface: sys::dSurfaceParameters {
                mode,
                mu: surface.mu,
                soft_erp: erp,
                soft_cfm: cfm,
                slip1: surface.slip,
                slip2: surface.slip,
                ..Default::default()
            },
            ..Default::default()
        };
        contact.geom.pos[..3].copy_from_slice(&point.position);
        contact.geom.normal[..3].copy_from_slice(&point.normal);
        contact.geom.depth = point.depth;
        contact.geom.g1 = g1;
        contact.geom.g2 = g2;
        // SAFETY: g1, g2 are live geoms of this world (read-only).
        let (b1, b2) = unsafe { (sys::dGeomGetBody(g1), sys::dGeomGetBody(g2)) };
        // SAFETY: the world and group are live; ODE copies `contact`; b1/b2
        // are live bodies of this world or null (the static environment).
        unsafe {
            let joint = sys::dJointCreateContact(self.world.raw_world(), self.group, &contact);
            if joint.is_null() {
                return Err(SimError::Create("contact joint"));
            }
            sys::dJointAttach(joint, b1, b2);
        }
        Ok(())
    }

    /// Removes every contact joint (after the step they were made for).
    pub fn clear_contacts(&mut self) {
        // SAFETY: the group is live; emptying destroys only its own joints.
        unsafe { sys::dJointGroupEmpty(self.group) };
    }

    fn geom_raw(&self, geom: Geom) -> sys::dGeomID {
        assert_eq!(geom.owner, self.serial, "a geom handle from another world");
        self.geoms[geom.index]
    }
}

impl Drop for ContactWorld {
    fn drop(&mut self) {
        // SAFETY: the contact joints (in the group) and the geoms are
        // destroyed exactly once, before the world and its bodies (the
        // `world` field drops after this body runs).
        unsafe {
            sys::dJointGroupDestroy(self.group);
            for &g in &self.geoms {
                sys::dGeomDestroy(g);
            }
        }
    }
}
