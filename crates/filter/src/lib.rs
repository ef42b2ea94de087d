#![no_std]
//! Attitude filters (to be built in issue 4).
