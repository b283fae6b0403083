//! What every pass stands on: the device ([`context`]), GPU resources ([`resources`]), reading
//! them back ([`readback`]), pipelines and bind groups ([`pipeline`], [`stage`]), timestamp
//! timing ([`timing`]) and the WGSL sources with their `#import` splicer ([`shader`]).

pub mod context;
pub mod pipeline;
pub mod readback;
pub mod resources;
pub mod shader;
pub mod stage;
pub mod timing;

pub use pipeline::{
    bind_entries, check_binding, cleared, color_target, compute_pipeline, depth_attachment,
    depth_test, dispatch, groups, layout_for, render_pipeline, Entry, Kind, WG,
};
pub use readback::{cast_vec, read_buffer, read_buffer_at, read_ranges, MappedRead, PendingRead};
pub use resources::{dvec3s, storage, storage_init, texture, uniform, vec4s, vec4s_with, write};
pub use stage::{checked_layout, encode_pipeline, encode_stage, ComputePass, ComputeStage};
pub use timing::PassTimer;
