#![no_std]
//! Fixed-size f32 MLP inference for the glider policy (work in progress).
