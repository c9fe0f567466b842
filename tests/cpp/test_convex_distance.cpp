// GJK on the model's convex polytopes against a brute-force distance (vertex-triangle and
// edge-edge pairs), and the signed distance, ground height and separating-axis gap.
#include "collision/convex_distance.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "armada/collision/collision_checker.hpp"

using namespace armada;
using armada::detail::convex_distance;
using armada::detail::convex_gap_along;
using armada::detail::convex_height_above;
using armada::detail::convex_signed_distance;
using armada::detail::convex_touch;

namespace {

Vec3 closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Minimizes over the triangle by its barycentric parametrization on a fine grid, then the
  // edges exactly: slow and simple, for reference only.
  const Vec3 n = (b - a).cross(c - a);
  const Vec3 proj = p - n.normalized() * (p - a).dot(n.normalized());
  const double area = n.norm();
  const double u = (c - b).cross(proj - b).dot(n) / (area * area), v = (a - c).cross(proj - c).dot(n) / (area * area);
  if (u >= 0 && v >= 0 && u + v <= 1) return proj;
  Vec3 best = a;
  for (auto [x, y] : {std::pair<Vec3, Vec3>{a, b}, {b, c}, {c, a}}) {
    const double t = std::clamp((p - x).dot(y - x) / (y - x).squaredNorm(), 0.0, 1.0);
    const Vec3 q = x + t * (y - x);
    if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
  }
  return best;
}

// The distance between two disjoint convex polytopes: the smallest over the vertices of each
// against the triangles of the other and over pairs of edges.
double brute_force_distance(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB) {
  std::vector<Vec3> va, vb;
  for (const Vec3& v : A.vertices) va.push_back(TA.apply(v));
  for (const Vec3& v : B.vertices) vb.push_back(TB.apply(v));
  double best = std::numeric_limits<double>::infinity();
  auto vertex_faces = [&](const std::vector<Vec3>& pts, const ConvexSpec& S, const std::vector<Vec3>& sv) {
    for (const Vec3& p : pts) {
      for (const auto& t : S.triangles) best = std::min(best, (closest_on_triangle(p, sv[t[0]], sv[t[1]], sv[t[2]]) - p).norm());
    }
  };
  vertex_faces(va, B, vb);
  vertex_faces(vb, A, va);
  for (const auto& ta : A.triangles) {
    for (const auto& tb : B.triangles) {
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) {
          const Vec3 &p1 = va[ta[i]], &q1 = va[ta[(i + 1) % 3]], &p2 = vb[tb[j]], &q2 = vb[tb[(j + 1) % 3]];
          best = std::min(best, std::sqrt(segment_distance_squared(p1.x(), p1.y(), p1.z(), q1.x(), q1.y(), q1.z(), p2.x(),
                                                                   p2.y(), p2.z(), q2.x(), q2.y(), q2.z())));
        }
      }
    }
  }
  return best;
}

Transform random_pose(std::mt19937_64& rng, double spread) {
  std::normal_distribution<double> g(0, 1);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  Transform T;
  T.R = q.normalized().toRotationMatrix();
  T.t = Vec3(g(rng), g(rng), g(rng)) * spread;
  return T;
}

}  // namespace

TEST(ConvexDistance, MatchesBruteForceOnTheUr5Polytopes) {
  const auto& convexes = ArmModel::ur5().convexes();
  ASSERT_EQ(convexes.size(), 8u) << "one polytope per UR5 link with geometry";
  std::mt19937_64 rng(5);
  int apart = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const ConvexSpec& A = convexes[rng() % convexes.size()];
    const ConvexSpec& B = convexes[rng() % convexes.size()];
    const Transform TA = random_pose(rng, 0.15), TB = random_pose(rng, 0.15);
    const double d = convex_distance(A, TA, B, TB, std::numeric_limits<double>::infinity(), -1.0);
    const double ref = brute_force_distance(A, TA, B, TB);
    if (d > 0) {
      ++apart;
      EXPECT_NEAR(d, ref, 1e-7) << "trial " << trial;
      EXPECT_NEAR(convex_signed_distance(A, TA, B, TB), ref - A.margin - B.margin, 1e-7);
    } else {
      // Intersecting: some vertex of one lies inside the other, or edges cross; either way
      // the signed distance is at most minus the margins.
      EXPECT_LE(convex_signed_distance(A, TA, B, TB), -A.margin - B.margin);
    }
    // The touch test agrees with the distance.
    EXPECT_EQ(convex_touch(A, TA, B, TB), d <= A.margin + B.margin);
  }
  EXPECT_GT(apart, 20);
}

TEST(ConvexDistance, EarlyExitBoundsAreOnTheRightSide) {
  const auto& convexes = ArmModel::ur5().convexes();
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 200; ++trial) {
    const ConvexSpec& A = convexes[rng() % convexes.size()];
    const ConvexSpec& B = convexes[rng() % convexes.size()];
    const Transform TA = random_pose(rng, 0.2), TB = random_pose(rng, 0.2);
    const double exact = convex_distance(A, TA, B, TB, std::numeric_limits<double>::infinity(), -1.0);
    Vec3 axis;
    const double above = convex_distance(A, TA, B, TB, 0.01, -1.0, &axis);
    if (above > 0.01) {
      // A lower bound past the threshold, proved by the separating axis it returns.
      EXPECT_LE(above, exact + 1e-9);
      EXPECT_GT(convex_gap_along(A, TA, B, TB, axis.normalized()), 0.01 - 1e-9);
    } else {
      EXPECT_NEAR(above, exact, 1e-7);
    }
    const double below = convex_distance(A, TA, B, TB, std::numeric_limits<double>::infinity(), 0.05);
    if (below <= 0.05) {
      EXPECT_GE(below, exact - 1e-9);
    }
  }
}

TEST(ConvexDistance, TwoBoxesAndTheGround) {
  // Unit cubes of the model format, 0.3 apart along x, one rotated about x (faces stay parallel).
  ConvexSpec cube;
  for (int i = 0; i < 8; ++i) cube.vertices.emplace_back(i & 1 ? 0.5 : -0.5, i & 2 ? 0.5 : -0.5, i & 4 ? 0.5 : -0.5);
  cube.margin = 0.01;
  cube.compute_derived();  // no triangles: the face normals are set below
  for (int k = 0; k < 3; ++k) cube.normals.push_back(Vec3::Unit(k)), cube.normals.push_back(-Vec3::Unit(k));
  Transform TA, TB;
  TB.t = Vec3(1.3, 0.2, -0.1);
  TB.R = Eigen::AngleAxisd(0.7, Vec3::UnitX()).toRotationMatrix();
  EXPECT_NEAR(convex_distance(cube, TA, cube, TB, 1e9, -1), 0.3, 1e-9);
  EXPECT_FALSE(convex_touch(cube, TA, cube, TB));
  TB.t.x() = 1.015;  // 0.015 apart: within the two 0.01 margins
  EXPECT_TRUE(convex_touch(cube, TA, cube, TB));
  EXPECT_NEAR(convex_signed_distance(cube, TA, cube, TB), -0.005, 1e-9);
  TB.t.x() = 0.9;  // 0.1 deep along x, the face normals' smallest overlap
  EXPECT_EQ(convex_distance(cube, TA, cube, TB, 1e9, -1), 0.0);
  EXPECT_NEAR(convex_signed_distance(cube, TA, cube, TB), -0.1 - 0.02, 1e-9);
  // The lowest vertex of the cube turned by 0.7 rad about x lies 0.5 (sin 0.7 + cos 0.7) below
  // its centre.
  EXPECT_NEAR(convex_height_above(cube, TB, -1.0), -0.1 - 0.5 * (std::sin(0.7) + std::cos(0.7)) - 0.01 + 1.0, 1e-9);
}

TEST(ConvexDistance, DisjointBoxesProveSeparation) {
  // Whenever the boxes are reported apart, the polytopes are apart by more than the margins;
  // and boxes far apart are always reported so.
  const auto& convexes = ArmModel::ur5().convexes();
  std::mt19937_64 rng(21);
  int apart = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const ConvexSpec& A = convexes[rng() % convexes.size()];
    const ConvexSpec& B = convexes[rng() % convexes.size()];
    const Transform TA = random_pose(rng, 0.2), TB = random_pose(rng, 0.2);
    if (armada::detail::convex_boxes_apart(A, TA, B, TB)) {
      ++apart;
      EXPECT_FALSE(convex_touch(A, TA, B, TB)) << "trial " << trial;
    }
    const double centres = (TA.apply(A.box_centre) - TB.apply(B.box_centre)).norm();
    if (centres > A.box_half.norm() + B.box_half.norm()) {
      EXPECT_TRUE(armada::detail::convex_boxes_apart(A, TA, B, TB));
    }
    EXPECT_LE(armada::detail::convex_box_bottom(A, TA), convex_height_above(A, TA, 0.0) + 1e-12);
  }
  EXPECT_GT(apart, 300);
}

// Support queries climb the edge graph of the hulls (ConvexSpec::climb): the gap along a
// direction must equal the one over every vertex, from any pose and direction.
TEST(ConvexDistance, ClimbingFindsTheFarthestVertex) {
  const auto& convexes = ArmModel::ur5().convexes();
  int climbing = 0;
  for (const ConvexSpec& c : convexes) climbing += c.climb;
  EXPECT_EQ(climbing, 7) << "every hull climbs; the 8-vertex ee_link box is scanned";
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0, 1);
  for (int trial = 0; trial < 2000; ++trial) {
    const ConvexSpec& A = convexes[rng() % convexes.size()];
    const ConvexSpec& B = convexes[rng() % convexes.size()];
    const Transform TA = random_pose(rng, 0.3), TB = random_pose(rng, 0.3);
    const Vec3 d = Vec3(g(rng), g(rng), g(rng)).normalized();
    double a_min = std::numeric_limits<double>::infinity(), b_max = -a_min;
    for (const Vec3& v : A.vertices) a_min = std::min(a_min, d.dot(TA.apply(v)));
    for (const Vec3& v : B.vertices) b_max = std::max(b_max, d.dot(TB.apply(v)));
    ASSERT_NEAR(convex_gap_along(A, TA, B, TB, d), a_min - b_max, 1e-12) << "trial " << trial;
  }
}

// A vertex set that is not convex (a vertex pushed out through a face) must not climb.
TEST(ConvexDistance, NonConvexPolytopesDoNotClimb) {
  ConvexSpec c = ArmModel::ur5().convexes()[3];
  ASSERT_TRUE(c.climb);
  const auto& t = c.triangles[0];
  const Vec3 centre = (c.vertices[t[0]] + c.vertices[t[1]] + c.vertices[t[2]]) / 3.0;
  c.vertices[t[0]] = centre + 0.05 * c.normals[0];
  c.compute_derived();
  EXPECT_FALSE(c.climb);
}
