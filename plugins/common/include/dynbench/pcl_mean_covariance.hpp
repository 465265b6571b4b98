// pcl::computeMeanAndCovarianceMatrix as PCL 1.13 computes it in float for a dense cloud: the sums
// shifted by the first point, divided by the count, then the covariance from the means. The
// published ERASOR (R-GPF's plane) and Octomap w G (RANSAC's refit) both call it; reproducing their
// labels needs these exact float operations in this order, so both use this one definition.
#pragma once

#include <cstddef>

#include <Eigen/Core>

namespace dynbench {

// `point(i)` gives the i-th of `n` points (n > 0) as an Eigen::Vector3f.
template <class PointAt>
void pcl_mean_and_covariance(std::size_t n, const PointAt& point, Eigen::Matrix3f& covariance,
                             Eigen::Vector3f& mean) {
  const Eigen::Vector3f k = point(0);
  float accu[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f p = point(i);
    const float x = p.x() - k.x();
    const float y = p.y() - k.y();
    const float z = p.z() - k.z();
    accu[0] += x * x;
    accu[1] += x * y;
    accu[2] += x * z;
    accu[3] += y * y;
    accu[4] += y * z;
    accu[5] += z * z;
    accu[6] += x;
    accu[7] += y;
    accu[8] += z;
  }
  const auto count = static_cast<float>(n);
  for (float& a : accu) a /= count;
  mean = {accu[6] + k.x(), accu[7] + k.y(), accu[8] + k.z()};
  covariance(0, 0) = accu[0] - accu[6] * accu[6];
  covariance(0, 1) = accu[1] - accu[6] * accu[7];
  covariance(0, 2) = accu[2] - accu[6] * accu[8];
  covariance(1, 1) = accu[3] - accu[7] * accu[7];
  covariance(1, 2) = accu[4] - accu[7] * accu[8];
  covariance(2, 2) = accu[5] - accu[8] * accu[8];
  covariance(1, 0) = covariance(0, 1);
  covariance(2, 0) = covariance(0, 2);
  covariance(2, 1) = covariance(1, 2);
}

}  // namespace dynbench
