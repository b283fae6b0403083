// The atom lookup's bind group (group 1 of the field passes, atoms.rs: atoms_entries), the same
// four buffers for every structure; what each holds is the structure's (atoms_*.wgsl).
@group(1) @binding(0) var<storage, read> atom_info: GridInfo;     // grid: origin, cell, dims; hash: origin = −c, dims.x = hs
@group(1) @binding(1) var<storage, read> atom_index: array<u32>;  // grid: cell starts (ncells + 1); hash: per bucket first, count
@group(1) @binding(2) var<storage, read> atom_pos: array<vec4f>;  // grid: sorted by cell; hash: attribute pool
@group(1) @binding(3) var<storage, read> atom_vel: array<vec4f>;
