// PCL's KLD-adaptive particle filter tracker (pcl::tracking, as in PCL's tracking sample) on a
// sequence of organized PCD frames, the anchor of coopkin's tracking benchmark.
//
//   kld_track MODEL.pcd INIT.txt FRAMES_DIR N_FRAMES OUT.csv [GRID_M]
//
// MODEL.pcd: the object's surface points in its own frame [m]; INIT.txt: T_camera_object (4x4,
// row-major) at frame 0; FRAMES_DIR/f%05d.pcd for k = 1 .. N_FRAMES-1 (frame 0 is the
// initialization). Each frame is cropped to NaN-free points, down-sampled on a GRID_M grid
// (default 0.01 m), and given to the tracker on one thread. OUT.csv: k, the 16 entries of the
// estimated T_camera_object (row-major), the process's CPU milliseconds from the loaded cloud to
// the pose (std::clock: other jobs on a loaded machine do not count) and the wall milliseconds.
#include <pcl/filters/approximate_voxel_grid.h>
#include <pcl/filters/filter.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>
#include <pcl/search/octree.h>
#include <pcl/tracking/approx_nearest_pair_point_cloud_coherence.h>
#include <pcl/tracking/distance_coherence.h>
#include <pcl/tracking/kld_adaptive_particle_filter_omp.h>
#include <pcl/tracking/tracking.h>

#include <chrono>
#include <ctime>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

using Point = pcl::PointXYZ;
using Cloud = pcl::PointCloud<Point>;
using Particle = pcl::tracking::ParticleXYZRPY;
using Tracker = pcl::tracking::KLDAdaptiveParticleFilterOMPTracker<Point, Particle>;

static Cloud::Ptr downsample(const Cloud::ConstPtr &in, float grid) {
  Cloud::Ptr dense(new Cloud), out(new Cloud);
  std::vector<int> idx;
  pcl::removeNaNFromPointCloud(*in, *dense, idx);
  pcl::ApproximateVoxelGrid<Point> vg;
  vg.setLeafSize(grid, grid, grid);
  vg.setInputCloud(dense);
  vg.filter(*out);
  return out;
}

int main(int argc, char **argv) {
  if (argc < 6) {
    std::cerr << "usage: kld_track MODEL.pcd INIT.txt FRAMES_DIR N_FRAMES OUT.csv [GRID_M]\n";
    return 2;
  }
  const std::string dir = argv[3];
  const int n_frames = std::stoi(argv[4]);
  const float grid = argc > 6 ? std::stof(argv[6]) : 0.01f;
  Cloud::Ptr model(new Cloud);
  if (pcl::io::loadPCDFile<Point>(argv[1], *model) < 0 || model->empty()) {
    std::cerr << "kld_track: cannot read the model " << argv[1] << "\n";
    return 2;
  }
  Eigen::Matrix4f T0;
  std::ifstream init(argv[2]);
  for (int i = 0; i < 16; ++i) {
    if (!(init >> T0(i / 4, i % 4))) {
      std::cerr << "kld_track: " << argv[2] << " does not hold 16 numbers\n";
      return 2;
    }
  }
  // The parameters of PCL's tracking sample (apps/src/openni_tracking.cpp), on one thread.
  std::vector<double> step_cov(6, 0.015 * 0.015);
  for (int i = 3; i < 6; ++i) step_cov[i] *= 40.0;
  Tracker::Ptr tracker(new Tracker(1));
  Particle bin;
  bin.x = bin.y = bin.z = bin.roll = bin.pitch = bin.yaw = 0.1f;
  tracker->setMaximumParticleNum(1000);
  tracker->setDelta(0.99);
  tracker->setEpsilon(0.2);
  tracker->setBinSize(bin);
  tracker->setStepNoiseCovariance(step_cov);
  tracker->setInitialNoiseCovariance(std::vector<double>(6, 0.00001));
  tracker->setInitialNoiseMean(std::vector<double>(6, 0.0));
  tracker->setIterationNum(1);
  tracker->setParticleNum(600);
  tracker->setResampleLikelihoodThr(0.0);
  tracker->setUseNormal(false);
  auto coherence = pcl::make_shared<pcl::tracking::ApproxNearestPairPointCloudCoherence<Point>>();
  coherence->addPointCoherence(pcl::make_shared<pcl::tracking::DistanceCoherence<Point>>());
  coherence->setSearchMethod(pcl::make_shared<pcl::search::Octree<Point>>(0.01));
  coherence->setMaximumDistance(0.01);
  tracker->setCloudCoherence(coherence);
  Cloud::Ptr ref(new Cloud);
  pcl::ApproximateVoxelGrid<Point> vg;
  vg.setLeafSize(grid, grid, grid);
  vg.setInputCloud(model);
  vg.filter(*ref);
  tracker->setReferenceCloud(ref);
  tracker->setTrans(Eigen::Affine3f(T0));

  std::FILE *out = std::fopen(argv[5], "w");
  if (!out) {
    std::cerr << "kld_track: cannot write " << argv[5] << "\n";
    return 2;
  }
  for (int k = 1; k < n_frames; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "/f%05d.pcd", k);
    Cloud::Ptr frame(new Cloud);
    if (pcl::io::loadPCDFile<Point>(dir + name, *frame) < 0) {
      std::cerr << "kld_track: cannot read " << dir << name << "\n";
      return 2;
    }
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    tracker->setInputCloud(downsample(frame, grid));
    tracker->compute();
    const Eigen::Matrix4f T = tracker->toEigenMatrix(tracker->getResult()).matrix();
    const double cpu_ms = 1e3 * double(std::clock() - c0) / CLOCKS_PER_SEC;
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(out, "%d", k);
    for (int i = 0; i < 16; ++i) std::fprintf(out, ",%.9g", T(i / 4, i % 4));
    std::fprintf(out, ",%.4f,%.4f\n", cpu_ms, ms);
  }
  std::fclose(out);
  return 0;
}
