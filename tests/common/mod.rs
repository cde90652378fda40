//! Reference computations and the property-test harness shared by several
//! test crates (each file under tests/ is its own crate) and by the GP's
//! unit tests, which include this module by path, so each is written once.
//! Each includer uses a part of it.
#![allow(dead_code)]

pub mod dense;
pub mod property;
