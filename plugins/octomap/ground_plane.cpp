#include "ground_plane.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <climits>
#include <cmath>
#include <limits>
#include <random>
#include <utility>

#include "dynbench/pcl_mean_covariance.hpp"

namespace dynbench::octomap_method {

double Plane::height_at(double x, double y) const {
  if (std::abs(normal.z()) < 1e-12) return std::numeric_limits<double>::quiet_NaN();
  return -(normal.x() * x + normal.y() * y + offset) / normal.z();
}

namespace {

// Normalised, pointing up; nullopt for a degenerate (collinear) sample.
std::optional<Plane> plane_through(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                   const Eigen::Vector3d& c) {
  Eigen::Vector3d normal = (b - a).cross(c - a);
  const double norm = normal.norm();
  if (!(norm > 1e-12)) return std::nullopt;
  normal /= norm;
  if (normal.z() < 0) normal = -normal;
  return Plane{normal, -normal.dot(a)};
}

bool is_horizontal(const Plane& plane, double cos_limit) { return plane.normal.z() >= cos_limit; }

std::size_t count_inliers(const std::vector<Eigen::Vector3f>& points,
                          const std::vector<std::uint32_t>& candidates, const Plane& plane,
                          double threshold) {
  const Eigen::Vector3f normal = plane.normal.cast<float>();
  const float offset = static_cast<float>(plane.offset);
  const float band = static_cast<float>(threshold);
  const std::int64_t n = static_cast<std::int64_t>(candidates.size());
  // Serial on purpose: ~0.1 ms per model; a parallel region per RANSAC iteration costs more than
  // it saves (and spins when the machine is oversubscribed).
  std::size_t count = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    if (std::abs(normal.dot(points[candidates[i]]) + offset) <= band) ++count;
  }
  return count;
}

std::vector<std::uint32_t> select_inliers(const std::vector<Eigen::Vector3f>& points,
                                          const std::vector<std::uint32_t>& candidates,
                                          const Plane& plane, double threshold) {
  std::vector<std::uint32_t> inliers;
  for (std::uint32_t i = 0; i < candidates.size(); ++i) {
    if (std::abs(plane.signed_distance(points[candidates[i]])) <= threshold) inliers.push_back(i);
  }
  return inliers;
}

// Least-squares plane through the inliers: the eigenvector of the smallest eigenvalue of their
// covariance (what PCL's optimizeModelCoefficients computes).
std::optional<Plane> refit(const std::vector<Eigen::Vector3f>& points,
                           const std::vector<std::uint32_t>& candidates,
                           const std::vector<std::uint32_t>& inliers) {
  if (inliers.size() < 3) return std::nullopt;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const std::uint32_t i : inliers) centroid += points[candidates[i]].cast<double>();
  centroid /= static_cast<double>(inliers.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const std::uint32_t i : inliers) {
    const Eigen::Vector3d d = points[candidates[i]].cast<double>() - centroid;
    covariance.noalias() += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  if (solver.info() != Eigen::Success) return std::nullopt;
  Eigen::Vector3d normal = solver.eigenvectors().col(0).normalized();
  if (normal.z() < 0) normal = -normal;
  return Plane{normal, -normal.dot(centroid)};
}

}  // namespace

namespace {

// ---- PCL 1.13, as the published build ran it ----------------------------------------------
// The expressions below are PCL's own, written with the same Eigen 3.4 types, so that the float
// operations and their order are the same (Eigen vectorises a 4-float dot product as
// (x0 y0 + x2 y2) + (x1 y1 + x3 y3) on any x86-64 build; this library is built without fused
// multiply-adds, as Debian's PCL is).

// boost::variate_generator<boost::mt19937&, boost::uniform_int<>(0, INT_MAX)>: boost maps the
// engine's 2^32 values onto the 2^31 wanted with buckets of two, so a draw is the engine's output
// halved; boost's mt19937 is std::mt19937.
class PclRandom {
 public:
  explicit PclRandom(std::uint32_t seed) : engine_(seed) {}
  int operator()() { return static_cast<int>(engine_() >> 1); }

 private:
  std::mt19937 engine_;
};

// SampleConsensusModelPerpendicularPlane<PointXYZ> over the cloud points[cloud[i]].
class PclPerpendicularPlane {
 public:
  PclPerpendicularPlane(const std::vector<Eigen::Vector3f>& points, const std::vector<std::uint32_t>& cloud,
                        double eps_angle, std::uint32_t seed)
      : points_(points), cloud_(cloud), eps_angle_(eps_angle), shuffled_(cloud.size()), rnd_(seed) {
    for (std::size_t i = 0; i < shuffled_.size(); ++i) shuffled_[i] = static_cast<int>(i);
  }

  std::size_t size() const { return cloud_.size(); }
  const Eigen::Vector3f& at(int i) const { return points_[cloud_[static_cast<std::size_t>(i)]]; }

  // getSamples: up to 1000 draws for a non-degenerate triple; false when none (or < 3 points).
  bool get_samples(int& iterations, std::array<int, 3>& samples) {
    if (shuffled_.size() < 3) {
      iterations = std::numeric_limits<int>::max() - 1;
      return false;
    }
    for (unsigned check = 0; check < kMaxSampleChecks; ++check) {
      const std::size_t n = shuffled_.size();
      for (std::size_t i = 0; i < 3; ++i) {
        std::swap(shuffled_[i], shuffled_[i + static_cast<std::size_t>(rnd_()) % (n - i)]);
      }
      for (std::size_t i = 0; i < 3; ++i) samples[i] = shuffled_[i];
      if (is_sample_good(samples)) return true;
    }
    return false;
  }

  bool is_sample_good(const std::array<int, 3>& s) const {
    const Eigen::Vector3f& p0 = at(s[0]);
    const Eigen::Vector3f& p1 = at(s[1]);
    const Eigen::Vector3f& p2 = at(s[2]);
    return !((p1 - p0).cross(p2 - p0).stableNorm() < Eigen::NumTraits<float>::dummy_precision());
  }

  bool compute_model_coefficients(const std::array<int, 3>& s, Eigen::VectorXf& model) const {
    const Eigen::Vector3f& p0 = at(s[0]);
    const Eigen::Vector3f& p1 = at(s[1]);
    const Eigen::Vector3f& p2 = at(s[2]);
    const Eigen::Vector3f cross = (p1 - p0).cross(p2 - p0);
    const float cross_norm = cross.stableNorm();
    if (cross_norm < Eigen::NumTraits<float>::dummy_precision()) return false;
    model.resize(4);
    model.template head<3>() = cross / cross_norm;
    model[3] = -1.0f * (model.template head<3>().dot(p0));
    return true;
  }

  // isModelValid: the normal within eps_angle of the axis (either sense).
  bool is_model_valid(const Eigen::VectorXf& model) const {
    if (model.size() != 4) return false;
    if (eps_angle_ > 0.0) {
      Eigen::Vector4f coeff = model;
      coeff[3] = 0.0f;
      const Eigen::Vector4f axis(0.0f, 0.0f, 1.0f, 0.0f);
      double rad = axis.normalized().dot(coeff.normalized());
      if (rad < -1.0) {
        rad = -1.0;
      } else if (rad > 1.0) {
        rad = 1.0;
      }
      double angle_diff = std::abs(std::acos(rad));
      angle_diff = (std::min)(angle_diff, M_PI - angle_diff);
      if (angle_diff > eps_angle_) return false;
    }
    return true;
  }

  static float distance(const Eigen::VectorXf& model, const Eigen::Vector3f& p) {
    const Eigen::Vector4f pt(p.x(), p.y(), p.z(), 1.0f);
    return std::abs(model.dot(pt));
  }

  // countWithinDistance (the library's portable build: no SSE4.1 / AVX2 variant).
  std::size_t count_within_distance(const Eigen::VectorXf& model, double threshold) const {
    if (!is_model_valid(model)) return 0;
    std::size_t count = 0;
    for (std::size_t i = 0; i < cloud_.size(); ++i) {
      if (distance(model, points_[cloud_[i]]) < threshold) ++count;
    }
    return count;
  }

  // selectWithinDistance; an invalid model leaves `inliers` as it was (PCL only logs an error).
  void select_within_distance(const Eigen::VectorXf& model, double threshold, std::vector<std::uint32_t>& inliers) const {
    if (!is_model_valid(model)) return;
    inliers.clear();
    for (std::uint32_t i = 0; i < cloud_.size(); ++i) {
      const float d = distance(model, points_[cloud_[i]]);
      if (d < threshold) inliers.push_back(i);
    }
  }

  void optimize_model_coefficients(const std::vector<std::uint32_t>& inliers, const Eigen::VectorXf& model,
                                   Eigen::VectorXf& optimized) const;

 private:
  static constexpr unsigned kMaxSampleChecks = 1000;

  const std::vector<Eigen::Vector3f>& points_;
  const std::vector<std::uint32_t>& cloud_;
  double eps_angle_;
  std::vector<int> shuffled_;
  PclRandom rnd_;
};

// pcl::computeRoots2 (note the double 4.0: that subtraction is in double).
void pcl_compute_roots2(const float& b, const float& c, Eigen::Vector3f& roots) {
  roots(0) = 0.0f;
  float d = static_cast<float>(b * b - 4.0 * c);
  if (d < 0.0) d = 0.0;
  const float sd = std::sqrt(d);
  roots(2) = 0.5f * (b + sd);
  roots(1) = 0.5f * (b - sd);
}

// pcl::computeRoots: the eigenvalues of a symmetric 3x3 matrix, ascending, in closed form.
void pcl_compute_roots(const Eigen::Matrix3f& m, Eigen::Vector3f& roots) {
  const float c0 = m(0, 0) * m(1, 1) * m(2, 2) + 2.0f * m(0, 1) * m(0, 2) * m(1, 2) -
                   m(0, 0) * m(1, 2) * m(1, 2) - m(1, 1) * m(0, 2) * m(0, 2) - m(2, 2) * m(0, 1) * m(0, 1);
  const float c1 = m(0, 0) * m(1, 1) - m(0, 1) * m(0, 1) + m(0, 0) * m(2, 2) - m(0, 2) * m(0, 2) +
                   m(1, 1) * m(2, 2) - m(1, 2) * m(1, 2);
  const float c2 = m(0, 0) + m(1, 1) + m(2, 2);
  if (std::abs(c0) < Eigen::NumTraits<float>::epsilon()) {
    pcl_compute_roots2(c2, c1, roots);
    return;
  }
  const float s_inv3 = static_cast<float>(1.0 / 3.0);
  const float s_sqrt3 = std::sqrt(3.0f);
  const float c2_over_3 = c2 * s_inv3;
  float a_over_3 = (c1 - c2 * c2_over_3) * s_inv3;
  if (a_over_3 > 0.0f) a_over_3 = 0.0f;
  const float half_b = 0.5f * (c0 + c2_over_3 * (2.0f * c2_over_3 * c2_over_3 - c1));
  float q = half_b * half_b + a_over_3 * a_over_3 * a_over_3;
  if (q > 0.0f) q = 0.0f;
  const float rho = std::sqrt(-a_over_3);
  const float theta = std::atan2(std::sqrt(-q), half_b) * s_inv3;
  const float cos_theta = std::cos(theta);
  const float sin_theta = std::sin(theta);
  roots(0) = c2_over_3 + 2.0f * rho * cos_theta;
  roots(1) = c2_over_3 - rho * (cos_theta + s_sqrt3 * sin_theta);
  roots(2) = c2_over_3 - rho * (cos_theta - s_sqrt3 * sin_theta);
  if (roots(0) >= roots(1)) std::swap(roots(0), roots(1));
  if (roots(1) >= roots(2)) {
    std::swap(roots(1), roots(2));
    if (roots(0) >= roots(1)) std::swap(roots(0), roots(1));
  }
  if (roots(0) <= 0) pcl_compute_roots2(c2, c1, roots);
}

// pcl::eigen33(mat, eigenvalue, eigenvector): the eigenvector of the smallest eigenvalue, as the
// longest cross product of two rows of (mat / scale - lambda I) (the first of equally long ones).
Eigen::Vector3f pcl_eigen33(const Eigen::Matrix3f& mat) {
  float scale = mat.cwiseAbs().maxCoeff();
  if (scale <= std::numeric_limits<float>::min()) scale = 1.0f;
  Eigen::Matrix3f scaled = mat / scale;
  Eigen::Vector3f eigenvalues;
  pcl_compute_roots(scaled, eigenvalues);
  scaled.diagonal().array() -= eigenvalues(0);
  Eigen::Matrix3f cross_product;
  cross_product << scaled.row(0).cross(scaled.row(1)), scaled.row(0).cross(scaled.row(2)),
      scaled.row(1).cross(scaled.row(2));
  const auto length = cross_product.rowwise().norm();
  Eigen::Index index = 0;
  const float longest = length.maxCoeff(&index);
  return cross_product.row(index) / longest;
}

void PclPerpendicularPlane::optimize_model_coefficients(const std::vector<std::uint32_t>& inliers,
                                                        const Eigen::VectorXf& model,
                                                        Eigen::VectorXf& optimized) const {
  if (!is_model_valid(model) || inliers.size() <= 3) {
    optimized = model;
    return;
  }
  Eigen::Matrix3f covariance;
  Eigen::Vector3f mean;
  pcl_mean_and_covariance(
      inliers.size(), [&](std::size_t i) { return at(static_cast<int>(inliers[i])); }, covariance, mean);
  const Eigen::Vector4f centroid(mean.x(), mean.y(), mean.z(), 1.0f);
  const Eigen::Vector3f normal = pcl_eigen33(covariance);
  optimized.resize(4);
  optimized[0] = normal[0];
  optimized[1] = normal[1];
  optimized[2] = normal[2];
  optimized[3] = 0.0f;
  optimized[3] = -1.0f * optimized.dot(centroid);
  if (!is_model_valid(optimized)) optimized = model;
}

}  // namespace

std::vector<std::uint32_t> pcl_perpendicular_plane(const std::vector<Eigen::Vector3f>& points,
                                                   const std::vector<std::uint32_t>& candidates,
                                                   const RansacSettings& settings,
                                                   Eigen::Vector4f* coefficients) {
  PclPerpendicularPlane model(points, candidates, settings.angle_threshold, settings.seed);
  const double threshold = settings.distance_threshold;
  if (candidates.empty()) return {};

  // RandomSampleConsensus::computeModel, single-threaded.
  int iterations = 0;
  std::size_t best_count = 0;
  double k = std::numeric_limits<double>::max();
  std::array<int, 3> selection{};
  bool have_model = false;
  Eigen::VectorXf model_coefficients(4), best(4);
  const double log_probability = std::log(1.0 - settings.probability);
  const double one_over_indices = 1.0 / static_cast<double>(candidates.size());
  unsigned skipped = 0;
  const unsigned max_skip = static_cast<unsigned>(settings.max_iterations) * 10;
  while (true) {
    if (!model.get_samples(iterations, selection)) break;
    if (!model.compute_model_coefficients(selection, model_coefficients)) {
      if (++skipped < max_skip) continue;
      break;
    }
    const std::size_t count = model.count_within_distance(model_coefficients, threshold);
    if (count > best_count) {
      best_count = count;
      best = model_coefficients;
      have_model = true;
      const double w = static_cast<double>(best_count) * one_over_indices;
      double p_no_outliers = 1.0 - std::pow(w, 3.0);
      p_no_outliers = (std::max)(std::numeric_limits<double>::epsilon(), p_no_outliers);
      p_no_outliers = (std::min)(1.0 - std::numeric_limits<double>::epsilon(), p_no_outliers);
      k = log_probability / std::log(p_no_outliers);
    }
    ++iterations;
    if (iterations > k) break;
    if (iterations > settings.max_iterations) break;
  }
  if (!have_model) return {};
  std::vector<std::uint32_t> inliers;
  model.select_within_distance(best, threshold, inliers);

  // SACSegmentation::segment with optimised coefficients: refit, then the refit's inliers.
  Eigen::VectorXf refined(4);
  model.optimize_model_coefficients(inliers, best, refined);
  model.select_within_distance(refined, threshold, inliers);
  if (coefficients) *coefficients = Eigen::Vector4f(refined[0], refined[1], refined[2], refined[3]);
  return inliers;
}

std::optional<PlaneFit> fit_horizontal_plane(const std::vector<Eigen::Vector3f>& points,
                                             const std::vector<std::uint32_t>& candidates,
                                             const RansacSettings& settings) {
  const std::size_t n = candidates.size();
  if (n < 3) return std::nullopt;
  const double cos_limit = std::cos(settings.angle_threshold);
  std::mt19937 rng(settings.seed);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);

  std::optional<Plane> best;
  std::size_t best_count = 0;
  double needed = static_cast<double>(settings.max_iterations);
  int iterations = 0;
  int skipped = 0;
  const int max_skipped = 10 * std::max(settings.max_iterations, 1);
  while (iterations < needed && iterations < settings.max_iterations && skipped < max_skipped) {
    const std::size_t a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || b == c || a == c) {
      ++skipped;
      continue;
    }
    const auto sample = plane_through(points[candidates[a]].cast<double>(),
                                      points[candidates[b]].cast<double>(),
                                      points[candidates[c]].cast<double>());
    if (!sample) {
      ++skipped;
      continue;
    }
    ++iterations;
    // A model outside the angle counts no inliers but uses up an iteration, as in PCL.
    if (!is_horizontal(*sample, cos_limit)) continue;
    const std::size_t count = count_inliers(points, candidates, *sample, settings.distance_threshold);
    if (count > best_count) {
      best_count = count;
      best = sample;
      // PCL's adaptive stop: enough iterations for `probability` of one all-inlier sample.
      const double w = static_cast<double>(count) / static_cast<double>(n);
      const double p_bad = std::clamp(1.0 - w * w * w, std::numeric_limits<double>::epsilon(),
                                      1.0 - std::numeric_limits<double>::epsilon());
      needed = std::log(1.0 - settings.probability) / std::log(p_bad);
    }
  }
  if (!best || best_count == 0) return std::nullopt;

  std::vector<std::uint32_t> inliers =
      select_inliers(points, candidates, *best, settings.distance_threshold);
  const auto refined = refit(points, candidates, inliers);
  if (!refined || !is_horizontal(*refined, cos_limit)) return std::nullopt;
  inliers = select_inliers(points, candidates, *refined, settings.distance_threshold);
  if (inliers.empty()) return std::nullopt;
  return PlaneFit{*refined, std::move(inliers)};
}

std::optional<Plane> segment_ground(const std::vector<Eigen::Vector3f>& points,
                                    const std::vector<std::uint32_t>& candidates,
                                    const Eigen::Vector3d& sensor,
                                    std::optional<double> mount_height,
                                    const GroundSettings& settings,
                                    std::vector<std::uint8_t>& is_ground) {
  if (candidates.size() < settings.min_points) return std::nullopt;
  if (settings.method == GroundMethod::largest_plane) {
    Eigen::Vector4f c;
    const std::vector<std::uint32_t> inliers = pcl_perpendicular_plane(points, candidates, settings.ransac, &c);
    if (inliers.empty()) return std::nullopt;
    for (const std::uint32_t i : inliers) is_ground[candidates[i]] = 1;
    Eigen::Vector3d normal = c.head<3>().cast<double>();
    double offset = c[3];
    if (normal.z() < 0) {
      normal = -normal;
      offset = -offset;
    }
    return Plane{normal, offset};
  }
  std::vector<std::uint32_t> remaining = candidates;
  for (int attempt = 0; attempt < settings.max_planes && remaining.size() > 10; ++attempt) {
    const auto fit = fit_horizontal_plane(points, remaining, settings.ransac);
    if (!fit) return std::nullopt;
    const double below_sensor = sensor.z() - fit->plane.height_at(sensor.x(), sensor.y());
    const bool is_ground_plane =
        mount_height ? std::abs(below_sensor - *mount_height) < settings.plane_distance
                     : below_sensor > 0;
    if (is_ground_plane) {
      for (const std::uint32_t i : fit->inliers) is_ground[remaining[i]] = 1;
      return fit->plane;
    }
    // A horizontal plane away from the ground (a roof, a table top): its points stay non-ground.
    std::vector<std::uint32_t> rest;
    rest.reserve(remaining.size() - fit->inliers.size());
    std::size_t next = 0;
    for (std::uint32_t i = 0; i < remaining.size(); ++i) {
      if (next < fit->inliers.size() && fit->inliers[next] == i) {
        ++next;
      } else {
        rest.push_back(remaining[i]);
      }
    }
    remaining.swap(rest);
  }
  return std::nullopt;
}

}  // namespace dynbench::octomap_method
