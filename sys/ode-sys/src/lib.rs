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
