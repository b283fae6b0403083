// A file sequence's atoms in the surface substeps of one scene step, on the GPU
// (GpuSurfaceParticles::moving_steps): substep j's atoms are those at the step's start moved on
// by their velocities for P.atom_time = j · Δt_sub seconds, where metasurf_core::sim
// (Simulation::try_step) places them on the CPU, so that every substep of a scene step goes to
// the GPU in one submission with one upload. The velocities are the field's in every substep.
#import params

@group(0) @binding(0) var<uniform> P: SimParams;
@group(0) @binding(1) var<storage, read> base_pos: array<vec4f>;
@group(0) @binding(2) var<storage, read> atom_vel: array<vec4f>;
@group(0) @binding(3) var<storage, read_write> atom_pos: array<vec4f>;

@compute @workgroup_size(256)
fn cs_main(th: Thread) {
    let i = thread_id(th);
    if (i >= P.m) { return; }
    let b = base_pos[i];
    atom_pos[i] = vec4f(b.xyz + atom_vel[i].xyz * P.atom_time, b.w);
}
