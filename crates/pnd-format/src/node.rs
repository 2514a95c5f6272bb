//! The 4D BVH node stored per level.

use bytemuck::{Pod, Zeroable};

/// One node of a level's 4D bounding volume hierarchy (40 bytes, 10 little-endian 4-byte fields).
///
/// The box bounds every element below the node in position `u` and projected normal `s`.
/// `count == 0` marks an interior node whose two children are nodes `first` and `first + 1`
/// (indices into the level's node array, always greater than the node's own index);
/// `count > 0` marks a leaf holding the level's elements `first .. first + count`.
/// The root is node 0 of each level.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Node {
    pub u_min: [f32; 2],
    pub u_max: [f32; 2],
    pub s_min: [f32; 2],
    pub s_max: [f32; 2],
    pub first: u32,
    pub count: u32,
}

const _: () = assert!(core::mem::size_of::<Node>() == 40);
const _: () = assert!(core::mem::align_of::<Node>() == 4);

impl Node {
    /// True for a leaf node.
    pub fn is_leaf(&self) -> bool {
        self.count > 0
    }
}
