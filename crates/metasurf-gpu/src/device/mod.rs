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
    bind, buf, check_binding, cleared, color_target, compute_pipeline, depth_attachment,
    depth_test, dispatch, groups, layout, render_pipeline, tex, Kind, WG,
};
pub use readback::{read_buffer, read_buffer_at};
pub use resources::{dvec3s, storage, storage_init, texture, uniform, vec4s, write};
pub use stage::{encode_pipeline, encode_stage, ComputeStage};
pub use timing::PassTimer;
