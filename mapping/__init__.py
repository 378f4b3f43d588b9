"""Points in world ENU → OctoMap occupancy → obstacle boxes for the planning field.

Modules: ``occupancy`` (the OctoMap adapter with its fast insertion path) with
``occupancy_tree`` (its operations on the OctoMap tree) and ``occupancy_files`` (``.bt`` /
``.ot`` files), the only modules importing ``octomap``; ``occupancy_index`` (the tree dump
and the voxel index), ``occupancy_regions`` (change reports, crop regions),
``occupancy_compare`` (``occupied_iou``), ``occupancy_types`` (config and report types);
``raycast`` / ``voxel_index`` / ``octree_stream`` (the numba kernels: one scan, the voxel
index, the ``.ot`` node stream) on ``packed_keys`` (the key packing and hash primitives
they share); ``boxes`` (voxels → merged boxes, per block), ``extract`` (map → obstacle
boxes, incremental, unknown-space policy).  Import the modules themselves: importing this
package loads neither octomap nor numba.
"""
