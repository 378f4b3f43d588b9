"""Points in world ENU → OctoMap occupancy → obstacle boxes for the planning field.

Modules: ``occupancy`` (the OctoMap adapter with its fast insertion path; the only module
importing ``octomap``), ``raycast`` / ``voxel_index`` / ``octree_stream`` (its numba
kernels: one scan, the voxel index, the ``.ot`` node stream) on ``packed_keys`` (the key
packing and hash primitives they share), ``occupancy_types`` (its config and report
types), ``boxes`` (voxels → merged boxes, per block), ``extract`` (map → obstacle boxes,
incremental, unknown-space policy).  Import the modules themselves: importing this
package loads neither octomap nor numba.
"""
