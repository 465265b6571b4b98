// The C entry points the Python harness calls through ctypes (harness/kernels/__init__.py).
// Each returns 0 on success, else writes a message into `error` (NUL-terminated, truncated to
// `error_size`) and returns 1: no C++ exception ever crosses into Python.
#include <algorithm>
#include <cstring>
#include <exception>
#include <memory>
#include <string>

#include "transfer.hpp"
#include "voxel_grid.hpp"

namespace {

int fail(const char* message, char* error, std::size_t error_size) {
  if (error != nullptr && error_size > 0) {
    std::strncpy(error, message, error_size - 1);
    error[error_size - 1] = '\0';
  }
  return 1;
}

// Runs `body`, turning any exception into fail()'s message.
template <class Body>
int guarded(const char* name, char* error, std::size_t error_size, Body body) {
  try {
    body();
    return 0;
  } catch (const std::exception& err) {
    return fail(err.what(), error, error_size);
  } catch (...) {
    return fail((std::string("unknown error in ") + name).c_str(), error, error_size);
  }
}

}  // namespace

extern "C" {

__attribute__((visibility("default"))) int dynbench_kernels_abi_version() { return 5; }

__attribute__((visibility("default"))) int dynbench_removed_by_cleaned_map(
    const float* gt_xyz, std::size_t gt_size, const float* output_xyz, std::size_t output_size, float threshold,
    unsigned threads, std::uint8_t* removed, char* error, std::size_t error_size) {
  return guarded("dynbench_removed_by_cleaned_map", error, error_size, [&] {
    dynbench::kernels::removed_by_cleaned_map({gt_xyz, gt_size}, {output_xyz, output_size}, threshold, removed,
                                              threads);
  });
}

// The voxel grid in two calls: build (it reports the voxel count, so Python can allocate the
// arrays), then take (copies the grid into them and frees it).
__attribute__((visibility("default"))) int dynbench_pcl_voxel_grid_build(
    const float* xyz, std::size_t size, const std::uint8_t* labels, float voxel_m, const std::int64_t* low,
    const int* bits, unsigned threads, void** grid, std::size_t* voxels, char* error, std::size_t error_size) {
  return guarded("dynbench_pcl_voxel_grid_build", error, error_size, [&] {
    auto built = std::make_unique<dynbench::kernels::PclVoxelGrid>(dynbench::kernels::pcl_voxel_grid(
        {xyz, size}, labels, voxel_m, {low[0], low[1], low[2]}, {bits[0], bits[1], bits[2]}, threads));
    *voxels = built->starts.size();
    *grid = built.release();
  });
}

__attribute__((visibility("default"))) void dynbench_pcl_voxel_grid_take(void* grid, std::int32_t* order,
                                                                          std::int32_t* starts, std::int64_t* keys,
                                                                          float* centroids, std::uint8_t* labels) {
  std::unique_ptr<dynbench::kernels::PclVoxelGrid> owned(static_cast<dynbench::kernels::PclVoxelGrid*>(grid));
  std::copy(owned->order.begin(), owned->order.end(), order);
  std::copy(owned->starts.begin(), owned->starts.end(), starts);
  std::copy(owned->keys.begin(), owned->keys.end(), keys);
  std::copy(owned->centroids.begin(), owned->centroids.end(), centroids);
  std::copy(owned->labels.begin(), owned->labels.end(), labels);
}

__attribute__((visibility("default"))) int dynbench_centroids_and_labels(
    const float* xyz, std::size_t size, const std::uint8_t* labels, const std::int32_t* rows,
    const std::int64_t* starts, std::size_t runs, unsigned threads, float* centroids, std::uint8_t* run_labels,
    char* error, std::size_t error_size) {
  return guarded("dynbench_centroids_and_labels", error, error_size, [&] {
    dynbench::kernels::centroids_and_labels({xyz, size}, labels, rows, starts, runs, centroids, run_labels, threads);
  });
}

__attribute__((visibility("default"))) int dynbench_voxel_prpr_match(
    const float* xyz, std::size_t size, const std::uint8_t* labels, const std::int32_t* order, const std::int32_t* starts,
    const std::int64_t* keys, const float* centroids, const std::uint8_t* voxel_labels, std::size_t voxels,
    const int* bits, const std::int64_t* dims, const std::uint8_t* kept, double match_distance, unsigned threads,
    std::int64_t* counts, char* error, std::size_t error_size) {
  return guarded("dynbench_voxel_prpr_match", error, error_size, [&] {
    const dynbench::kernels::PclVoxelGridView grid{order, size, starts, keys, centroids, voxel_labels, voxels};
    const auto result = dynbench::kernels::voxel_prpr_match({xyz, size}, labels, grid, {bits[0], bits[1], bits[2]},
                                                            {dims[0], dims[1], dims[2]}, kept, match_distance, threads);
    counts[0] = result.static_preserved;
    counts[1] = result.dynamic_preserved;
    counts[2] = result.estimate_voxels;
  });
}

__attribute__((visibility("default"))) int dynbench_mark_freedom_voxels(
    const float* xyz, std::size_t size, double inverse_voxel, const std::int64_t* low, const std::int64_t* dims,
    const std::uint8_t* labels, int want_dynamic, std::uint8_t* occupied, char* error, std::size_t error_size) {
  return guarded("dynbench_mark_freedom_voxels", error, error_size, [&] {
    dynbench::kernels::mark_freedom_voxels({xyz, size}, inverse_voxel, {low[0], low[1], low[2]},
                                           {dims[0], dims[1], dims[2]}, labels, want_dynamic != 0, occupied);
  });
}

}  // extern "C"
