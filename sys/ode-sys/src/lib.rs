//! Raw FFI to the Open Dynamics Engine (`ode/ode.h`, ODE 0.16, built with
//! `dReal = double`; the build script refuses anything else), just the
//! functions vbo uses.
//!
//! No logic lives here; the safe RAII wrappers are `vbo::sim`.
#![allow(non_camel_case_types, non_snake_case, non_upper_case_globals)]

use std::os::raw::{c_char, c_int, c_uint};

/// `dReal`: double precision (checked by `build.rs` from `ode.pc` and at run
/// time by `dCheckConfiguration("ODE_double_precision")`).
pub type dReal = f64;

macro_rules! opaque {
    ($($name:ident => $id:ident),* $(,)?) => {$(
        #[repr(C)]
        pub struct $name {
            _private: [u8; 0],
        }
        pub type $id = *mut $name;
    )*};
}

opaque!(
    dxWorld => dWorldID,
    dxBody => dBodyID,
    dxJoint => dJointID,
    dxJointGroup => dJointGroupID,
    dxThreadingImplementation => dThreadingImplementationID,
);

/// `dThreadingFunctionsInfo`: a table of function pointers that ODE hands
/// out and takes back; vbo only passes its address along.
#[repr(C)]
pub struct dThreadingFunctionsInfo {
    _private: [u8; 0],
}

/// `dMass`: mass, centre of gravity (a padded `dVector3`) and inertia (a
/// padded `dMatrix3`, 3 rows of 4).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct dMass {
    pub mass: dReal,
    pub c: [dReal; 4],
    pub I: [dReal; 12],
}

/// `dAllocateMaskAll`: every per-thread data set (basic and collision).
pub const dAllocateMaskAll: c_uint = !0;

/// Joint parameters (`D_ALL_PARAM_NAMES(0)` in `ode/common.h`): stops, a
/// motor's target speed and its force or torque limit.
pub const dParamLoStop: c_int = 0;
pub const dParamHiStop: c_int = 1;
pub const dParamVel: c_int = 2;
pub const dParamFMax: c_int = 5;

extern "C" {
    pub fn dInitODE2(uiInitFlags: c_uint) -> c_int;
    pub fn dAllocateODEDataForThread(uiAllocateFlags: c_uint) -> c_int;
    pub fn dGetConfiguration() -> *const c_char;
    pub fn dCheckConfiguration(token: *const c_char) -> c_int;

    pub fn dWorldCreate() -> dWorldID;
    pub fn dWorldDestroy(world: dWorldID);
    pub fn dWorldSetGravity(world: dWorldID, x: dReal, y: dReal, z: dReal);
    pub fn dWorldSetERP(world: dWorldID, erp: dReal);
    pub fn dWorldStep(world: dWorldID, stepsize: dReal) -> c_int;
    pub fn dWorldQuickStep(world: dWorldID, stepsize: dReal) -> c_int;
    pub fn dWorldSetStepThreadingImplementation(
        world: dWorldID,
        functions_info: *const dThreadingFunctionsInfo,
        threading_impl: dThreadingImplementationID,
    );

    pub fn dThreadingAllocateSelfThreadedImplementation() -> dThreadingImplementationID;
    pub fn dThreadingImplementationGetFunctions(
        impl_: dThreadingImplementationID,
    ) -> *const dThreadingFunctionsInfo;
    pub fn dThreadingFreeImplementation(impl_: dThreadingImplementationID);

    pub fn dBodyCreate(world: dWorldID) -> dBodyID;
    pub fn dBodyDestroy(body: dBodyID);
    pub fn dBodySetPosition(body: dBodyID, x: dReal, y: dReal, z: dReal);
    pub fn dBodySetQuaternion(body: dBodyID, q: *const dReal);
    pub fn dBodySetLinearVel(body: dBodyID, x: dReal, y: dReal, z: dReal);
    pub fn dBodySetAngularVel(body: dBodyID, x: dReal, y: dReal, z: dReal);
    pub fn dBodyGetPosition(body: dBodyID) -> *const dReal;
    pub fn dBodyGetLinearVel(body: dBodyID) -> *const dReal;
    pub fn dBodyGetAngularVel(body: dBodyID) -> *const dReal;
    pub fn dBodySetMass(body: dBodyID, mass: *const dMass);

    pub fn dMassSetZero(mass: *mut dMass);
    pub fn dMassSetParameters(
        mass: *mut dMass,
        themass: dReal,
        cgx: dReal,
        cgy: dReal,
        cgz: dReal,
        I11: dReal,
        I22: dReal,
        I33: dReal,
        I12: dReal,
        I13: dReal,
        I23: dReal,
    );

    pub fn dJointCreateHinge(world: dWorldID, group: dJointGroupID) -> dJointID;
    pub fn dJointDestroy(joint: dJointID);
    pub fn dJointAttach(joint: dJointID, body1: dBodyID, body2: dBodyID);
    pub fn dJointSetHingeAnchor(joint: dJointID, x: dReal, y: dReal, z: dReal);
    pub fn dJointSetHingeAxis(joint: dJointID, x: dReal, y: dReal, z: dReal);
    pub fn dJointGetHingeAngle(joint: dJointID) -> dReal;
    pub fn dJointGetHingeAngleRate(joint: dJointID) -> dReal;
    pub fn dJointAddHingeTorque(joint: dJointID, torque: dReal);
    pub fn dJointSetHingeParam(joint: dJointID, parameter: c_int, value: dReal);
}

// ---------------------------------------------------------------------------
// uBot-5 additions (issue #7): geoms, contacts, joint groups, body
// orientation and forces. Layouts copied from /usr/include/ode/contact.h,
// collision.h, objects.h and common.h of ODE 0.16 with dReal = double.
// ---------------------------------------------------------------------------

opaque!(
    dxSpace => dSpaceID,
    dxGeom => dGeomID,
);

/// More joint parameters (`D_ALL_PARAM_NAMES(0)`): the motor's constraint
/// force mixing, and the stops' error reduction and constraint force mixing.
pub const dParamCFM: c_int = 8;
pub const dParamStopERP: c_int = 9;
pub const dParamStopCFM: c_int = 10;

/// `dContact*` surface mode flags (`ode/contact.h`).
pub const dContactSoftERP: c_int = 0x008;
pub const dContactSoftCFM: c_int = 0x010;
pub const dContactSlip1: c_int = 0x100;
pub const dContactSlip2: c_int = 0x200;
pub const dContactApprox1: c_int = 0x7000;

/// `dSurfaceParameters` (`ode/contact.h`): an `int` mode (padded to 8
/// bytes) followed by 14 reals, 120 bytes (checked against `sizeof` in C).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct dSurfaceParameters {
    pub mode: c_int,
    pub mu: dReal,
    pub mu2: dReal,
    pub rho: dReal,
    pub rho2: dReal,
    pub rhoN: dReal,
    pub bounce: dReal,
    pub bounce_vel: dReal,
    pub soft_erp: dReal,
    pub soft_cfm: dReal,
    pub motion1: dReal,
    pub motion2: dReal,
    pub motionN: dReal,
    pub slip1: dReal,
    pub slip2: dReal,
}

/// `dContactGeom` (`ode/contact.h`): position and normal (padded
/// `dVector3`), depth, the two geoms and their sides, 96 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct dContactGeom {
    pub pos: [dReal; 4],
    pub normal: [dReal; 4],
    pub depth: dReal,
    pub g1: dGeomID,
    pub g2: dGeomID,
    pub side1: c_int,
    pub side2: c_int,
}

impl Default for dContactGeom {
    fn default() -> Self {
        Self {
            pos: [0.0; 4],
            normal: [0.0; 4],
            depth: 0.0,
            g1: std::ptr::null_mut(),
            g2: std::ptr::null_mut(),
            side1: 0,
            side2: 0,
        }
    }
}

/// `dContact` (`ode/contact.h`): surface, geometry and the first friction
/// direction, 248 bytes.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct dContact {
    pub surface: dSurfaceParameters,
    pub geom: dContactGeom,
    pub fdir1: [dReal; 4],
}

extern "C" {
    pub fn dWorldSetCFM(world: dWorldID, cfm: dReal);

    pub fn dBodyGetQuaternion(body: dBodyID) -> *const dReal;
    pub fn dBodyGetRotation(body: dBodyID) -> *const dReal;
    pub fn dBodyAddForce(body: dBodyID, fx: dReal, fy: dReal, fz: dReal);
    pub fn dBodyAddTorque(body: dBodyID, fx: dReal, fy: dReal, fz: dReal);

    pub fn dJointGetHingeParam(joint: dJointID, parameter: c_int) -> dReal;

    pub fn dJointGroupCreate(max_size: c_int) -> dJointGroupID;
    pub fn dJointGroupDestroy(group: dJointGroupID);
    pub fn dJointGroupEmpty(group: dJointGroupID);
    pub fn dJointCreateContact(
        world: dWorldID,
        group: dJointGroupID,
        contact: *const dContact,
    ) -> dJointID;

    pub fn dCreatePlane(space: dSpaceID, a: dReal, b: dReal, c: dReal, d: dReal) -> dGeomID;
    pub fn dCreateSphere(space: dSpaceID, radius: dReal) -> dGeomID;
    pub fn dCreateBox(space: dSpaceID, lx: dReal, ly: dReal, lz: dReal) -> dGeomID;
    pub fn dCreateCapsule(space: dSpaceID, radius: dReal, length: dReal) -> dGeomID;
    pub fn dGeomDestroy(geom: dGeomID);
    pub fn dGeomSetBody(geom: dGeomID, body: dBodyID);
    pub fn dGeomGetBody(geom: dGeomID) -> dBodyID;
    pub fn dGeomSetPosition(geom: dGeomID, x: dReal, y: dReal, z: dReal);
    pub fn dGeomSetOffsetPosition(geom: dGeomID, x: dReal, y: dReal, z: dReal);
    pub fn dGeomSetOffsetQuaternion(geom: dGeomID, q: *const dReal);
    pub fn dCollide(
        o1: dGeomID,
        o2: dGeomID,
        flags: c_int,
        contact: *mut dContactGeom,
        skip: c_int,
    ) -> c_int;
}

#[cfg(test)]
mod layout {
    use super::*;

    #[test]
    fn contact_structs_match_ode_h() {
        assert_eq!(std::mem::size_of::<dSurfaceParameters>(), 120);
        assert_eq!(std::mem::size_of::<dContactGeom>(), 96);
        assert_eq!(std::mem::size_of::<dContact>(), 248);
        assert_eq!(std::mem::offset_of!(dContact, geom), 120);
        assert_eq!(std::mem::offset_of!(dContactGeom, g1), 72);
    }
}
