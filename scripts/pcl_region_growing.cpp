// PCL 1.13 RegionGrowing on a cloud that already has normals, for
// scripts/compare_region_growing.sh: reads a binary PCD written by
// `albedo convert` (fields x y z nx ny nz curvature ...), renames albedo's
// normal fields to PCL's, and times RegionGrowing::extract alone (the
// kd-tree build, the k-nearest search of every point and the growing), as
// issue 15 asks: PCL's normals and its reading are not counted.
//
//   g++ -O3 -march=native pcl_region_growing.cpp $(pkg-config --cflags --libs \
//       pcl_segmentation-1.13 pcl_io-1.13) -o pcl_region_growing
//   pcl_region_growing cloud.pcd K [SMOOTHNESS_DEG] [CURVATURE]
//
// Prints one line: points, clusters and the seconds of extract().
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/region_growing.h>

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s cloud.pcd K [SMOOTHNESS_DEG] [CURVATURE]\n", argv[0]);
    return 2;
  }
  const int k = std::atoi(argv[2]);
  const double smooth_deg = argc > 3 ? std::atof(argv[3]) : 3.0;
  const double curvature = argc > 4 ? std::atof(argv[4]) : 1.0;

  pcl::PCLPointCloud2 blob;
  if (pcl::io::loadPCDFile(argv[1], blob) != 0) {
    std::fprintf(stderr, "%s: cannot read\n", argv[1]);
    return 2;
  }
  for (auto& f : blob.fields) {
    if (f.name == "nx") f.name = "normal_x";
    if (f.name == "ny") f.name = "normal_y";
    if (f.name == "nz") f.name = "normal_z";
  }
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
  pcl::fromPCLPointCloud2(blob, *cloud);
  pcl::fromPCLPointCloud2(blob, *normals);
  // Points without a normal (NaN) are left out of the indices, as a PCL
  // user would filter them.
  pcl::IndicesPtr valid(new pcl::Indices);
  for (std::size_t i = 0; i < cloud->size(); ++i) {
    const auto& n = (*normals)[i];
    if (std::isfinite(n.normal_x) && std::isfinite((*cloud)[i].x)) valid->push_back(static_cast<int>(i));
  }

  const auto start = std::chrono::steady_clock::now();
  pcl::search::Search<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  pcl::RegionGrowing<pcl::PointXYZ, pcl::Normal> reg;
  reg.setMinClusterSize(50);
  reg.setSearchMethod(tree);
  reg.setNumberOfNeighbours(k);
  reg.setInputCloud(cloud);
  reg.setIndices(valid);
  reg.setInputNormals(normals);
  reg.setSmoothnessThreshold(static_cast<float>(smooth_deg / 180.0 * M_PI));
  reg.setCurvatureThreshold(static_cast<float>(curvature));
  std::vector<pcl::PointIndices> clusters;
  reg.extract(clusters);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("points %zu valid %zu clusters %zu extract_s %.3f\n", cloud->size(), valid->size(),
              clusters.size(), seconds);
  return 0;
}
