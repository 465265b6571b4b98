// Ground estimation for Octomap w G / w GF. The published benchmark's: PCL 1.13's
// SACSegmentation (SACMODEL_PERPENDICULAR_PLANE, SAC_RANSAC, optimised coefficients) on a
// scan's points, its one plane taken as the ground (pcl_perpendicular_plane below, reproduced
// draw for draw and in PCL's float arithmetic). The alternative: octomap_server's check that the
// plane lies at the base frame, trying further horizontal planes (fit_horizontal_plane).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace dynbench::octomap_method {

// The plane n . p + d = 0 with |n| = 1 and n_z >= 0 (the normal points up).
struct Plane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0.0;

  double signed_distance(const Eigen::Vector3f& point) const {
    return normal.dot(point.cast<double>()) + offset;
  }
  // The height of the plane above (x, y): z with n . (x, y, z) + d = 0.
  double height_at(double x, double y) const;
};

struct RansacSettings {
  double distance_threshold = 0.04;  // inlier band, metres
  double angle_threshold = 0.15;     // largest angle between the normal and +z, radians
  int max_iterations = 50;           // PCL's default; fewer when the inlier share allows
  double probability = 0.99;         // PCL's default confidence for the adaptive stop
  std::uint32_t seed = 12345;        // PCL's fixed seed: runs are repeatable
};

struct PlaneFit {
  Plane plane;
  std::vector<std::uint32_t> inliers;  // indices into the candidate list, ascending
};

// Fits the best plane through `points[candidates]` within `angle_threshold` of horizontal:
// RANSAC on 3-point samples, then a least-squares refit on the inliers and a final inlier
// selection with the refined plane (PCL's setOptimizeCoefficients). nullopt when fewer than 3
// candidates or no valid sample was found.
std::optional<PlaneFit> fit_horizontal_plane(const std::vector<Eigen::Vector3f>& points,
                                             const std::vector<std::uint32_t>& candidates,
                                             const RansacSettings& settings);

// PCL 1.13's SACSegmentation<pcl::PointXYZ> with SACMODEL_PERPENDICULAR_PLANE around +z and
// SAC_RANSAC, setOptimizeCoefficients(true), the cloud being `points[candidates]` in that order:
// the indices into `candidates` (ascending) of the points segment() returns as the plane's
// inliers; empty when PCL finds none. It draws its samples as PCL does (boost::mt19937 seeded
// 12345 per call, uniform_int over [0, INT_MAX], a partial Fisher-Yates shuffle of the indices
// kept across draws), counts inliers strictly below the threshold in float, stops adaptively
// after at most max_iterations + 1 models, refits by PCL's float covariance and eigen33 and
// selects the inliers of the refit. `coefficients`, when given, gets the final (a, b, c, d).
std::vector<std::uint32_t> pcl_perpendicular_plane(const std::vector<Eigen::Vector3f>& points,
                                                   const std::vector<std::uint32_t>& candidates,
                                                   const RansacSettings& settings,
                                                   Eigen::Vector4f* coefficients = nullptr);

enum class GroundMethod {
  // The published benchmark: the one plane PCL's segmentation returns is the ground, wherever it
  // is (its planeDistance is read but never used).
  largest_plane,
  // octomap_server's rule: a horizontal plane is the ground only near the base frame; others
  // (roofs, platforms) are set aside and the next one is tried.
  by_plane_distance,
};

struct GroundSettings {
  GroundMethod method = GroundMethod::largest_plane;
  RansacSettings ransac;
  // octomap_server's groundFilterPlaneDistance: a horizontal plane is the ground only when the
  // base frame (the sensor origin lowered by the mount height) lies within this distance of it.
  double plane_distance = 0.15;
  int max_planes = 5;  // horizontal planes tried per scan before giving up (roofs, tables, ...)
  std::size_t min_points = 50;  // smaller scans get no ground (as PCL-based octomap_server)
};

// Splits `points[candidates]` into ground and non-ground: is_ground[i] is set for the ground
// inliers (i indexes `points`). Fewer than min_points candidates: no ground. largest_plane: PCL's
// plane, returned as a Plane (nullopt when none). by_plane_distance: the base frame is `sensor` lowered by `mount_height` along world
// z; when the mount height is not known (nullopt) the first horizontal plane below the sensor is
// taken (the caller then knows the mount height). Returns the ground plane, or nullopt (no point
// is ground) when no horizontal plane passes the check.
std::optional<Plane> segment_ground(const std::vector<Eigen::Vector3f>& points,
                                    const std::vector<std::uint32_t>& candidates,
                                    const Eigen::Vector3d& sensor,
                                    std::optional<double> mount_height,
                                    const GroundSettings& settings,
                                    std::vector<std::uint8_t>& is_ground);

}  // namespace dynbench::octomap_method
