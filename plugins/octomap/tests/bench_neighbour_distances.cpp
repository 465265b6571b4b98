// Benchmark of the statistical outlier filter's k-NN on real scans: mean_neighbour_distances()
// with the kernels this CPU runs and with the portable ones, against the textbook way, a
// nanoflann kd-tree and one knnSearch(k + 1) per point (PCL's StatisticalOutlierRemoval does the
// same on FLANN), on all cores. Prints the best of some rounds per scan and whether the three
// agree on the filter's verdicts.
//
//   build/<dir>/tests/bench_neighbour_distances SEQ_DIR [SCANS [ROUNDS]]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <nanoflann.hpp>
#include <vector>

#include "dynbench/sequence.hpp"
#include "neighbour_distances.hpp"

namespace {

using dynbench::octomap_method::mean_neighbour_distances;
namespace float_kernels = dynbench::octomap_method::float_kernels;

struct Cloud {
  const std::vector<Eigen::Vector3f>& points;
  std::size_t kdtree_get_point_count() const { return points.size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return points[i][static_cast<int>(dim)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

std::vector<double> nanoflann_mean_distances(const std::vector<Eigen::Vector3f>& points, std::size_t k) {
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Cloud>, Cloud, 3, std::uint32_t>;
  const Cloud cloud{points};
  Tree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(32));
  tree.buildIndex();
  std::vector<double> mean(points.size());
  const std::int64_t n = static_cast<std::int64_t>(points.size());
#pragma omp parallel
  {
    std::vector<std::uint32_t> index(k + 1);
    std::vector<float> squared(k + 1);
#pragma omp for schedule(dynamic, 512)
    for (std::int64_t i = 0; i < n; ++i) {
      const std::size_t found = tree.knnSearch(points[static_cast<std::size_t>(i)].data(), k + 1, index.data(), squared.data());
      double sum = 0.0;
      for (std::size_t j = 1; j < found; ++j) sum += std::sqrt(static_cast<double>(squared[j]));
      mean[static_cast<std::size_t>(i)] = sum / static_cast<double>(k);
    }
  }
  return mean;
}

// The filter's verdicts (1.0 sigma): 1 for noise.
std::vector<bool> noise(const std::vector<double>& mean) {
  double sum = 0.0, sum_sq = 0.0;
  for (const double d : mean) sum += d, sum_sq += d * d;
  const double n = static_cast<double>(mean.size());
  const double threshold = sum / n + std::sqrt(std::max(0.0, (sum_sq - sum * sum / n) / (n - 1.0)));
  std::vector<bool> out;
  for (const double d : mean) out.push_back(d > threshold);
  return out;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s SEQ_DIR [SCANS [ROUNDS]]\n", argv[0]);
    return 2;
  }
  const auto files = dynbench::list_scan_files(argv[1]);
  const std::size_t scans = std::min(files.size(), argc > 2 ? static_cast<std::size_t>(std::atoi(argv[2])) : 3);
  const int rounds = argc > 3 ? std::atoi(argv[3]) : 5;
  constexpr std::size_t k = 50;
  std::vector<dynbench::Scan> clouds;
  std::size_t points = 0;
  for (std::size_t s = 0; s < scans; ++s) {
    clouds.push_back(dynbench::read_scan(files[s * files.size() / scans]));  // spread over the sequence
    points += clouds.back().cloud.size();
  }

  struct Variant {
    Variant(const char* name, std::vector<double> (*run)(const std::vector<Eigen::Vector3f>&)) : name(name), run(run) {}
    const char* name;
    std::vector<double> (*run)(const std::vector<Eigen::Vector3f>&);
    double best = 1e30;
    std::vector<std::vector<bool>> verdicts;
  };
  Variant variants[] = {
      {"nanoflann knnSearch", [](const std::vector<Eigen::Vector3f>& p) { return nanoflann_mean_distances(p, k); }},
      {"mean_neighbour_distances, best kernels",
       [](const std::vector<Eigen::Vector3f>& p) { return mean_neighbour_distances(p, k); }},
      {"mean_neighbour_distances, portable kernels",
       [](const std::vector<Eigen::Vector3f>& p) { return mean_neighbour_distances(p, k, float_kernels::portable()); }},
  };
  for (int round = 0; round < rounds; ++round) {
    for (Variant& variant : variants) {  // interleaved: a slow spell of the machine hits all alike
      variant.verdicts.clear();
      const auto start = std::chrono::steady_clock::now();
      for (const auto& scan : clouds) variant.verdicts.push_back(noise(variant.run(scan.cloud.points)));
      variant.best = std::min(variant.best, seconds_since(start) / static_cast<double>(scans));
    }
  }
  std::printf("%zu scans, %.0f k points each, k = %zu, best of %d rounds; AVX2 kernels: %s\n", scans,
              static_cast<double>(points) / static_cast<double>(scans) / 1e3, k, rounds,
              float_kernels::avx2() ? "yes" : "no");
  bool agree = true;
  for (const Variant& variant : variants) {
    std::printf("  %-44s %.4f s/scan  %.2f x nanoflann\n", variant.name, variant.best, variant.best / variants[0].best);
    agree = agree && variant.verdicts == variants[0].verdicts;
  }
  std::printf("verdicts (noise or not) %s\n", agree ? "identical" : "DIFFER");
  return agree ? 0 : 1;
}
