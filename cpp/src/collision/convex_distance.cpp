#include "collision/convex_distance.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace armada::detail {
namespace {

// The vertex of a climbable polytope (ConvexSpec::climb) farthest along the frame direction
// `local`: steepest ascent along the edge graph from `start`. On a convex polytope a vertex
// that no neighbour beats is the farthest of all; a few steps from a good start replace a scan
// of every vertex.
int climb_support(const ConvexSpec& A, const Vec3& local, int start) {
  const double lx = local.x(), ly = local.y(), lz = local.z();
  const Vec3* v = A.vertices.data();
  const int* first = A.neighbour_start.data();
  const int* next = A.neighbours.data();
  int at = start;
  double best = v[at].x() * lx + v[at].y() * ly + v[at].z() * lz;
  for (;;) {
    int move = -1;
    for (int e = first[at]; e < first[at + 1]; ++e) {
      const Vec3& w = v[next[e]];
      const double dot = w.x() * lx + w.y() * ly + w.z() * lz;
      if (dot > best) best = dot, move = next[e];
    }
    if (move < 0) return at;
    at = move;
  }
}
// The start for a direction without a hint: the farthest vertex along the frame axis nearest it.
int axis_start(const ConvexSpec& A, const Vec3& local) {
  int k;
  local.cwiseAbs().maxCoeff(&k);
  return A.axis_vertex[2 * k + (local[k] > 0 ? 1 : 0)];
}

// The vertex of A (posed by T) farthest along the world direction d. With `hint` (a vertex
// index, -1 for none) a climbable polytope climbs from the hint and leaves the answer there.
Vec3 support(const ConvexSpec& A, const Transform& T, const Vec3& d, int* hint = nullptr) {
  const Vec3 local = T.R.transpose() * d;
  if (A.climb) {
    const int start = hint && *hint >= 0 ? *hint : axis_start(A, local);
    const int best = climb_support(A, local, start);
    if (hint) *hint = best;
    return T.apply(A.vertices[best]);
  }
  const double lx = local.x(), ly = local.y(), lz = local.z();
  const int n = A.soa_stride;
  const double *x = A.soa.data(), *y = x + n, *z = y + n;
  // Dots eight at a time, then the first index of the largest.
  double best_dot = -std::numeric_limits<double>::infinity();
  int best = 0;
  for (int block = 0; block < n; block += 8) {
    double dots[8];
    double block_best = -std::numeric_limits<double>::infinity();
#pragma omp simd reduction(max : block_best)
    for (int k = 0; k < 8; ++k) {
      dots[k] = x[block + k] * lx + y[block + k] * ly + z[block + k] * lz;
      block_best = std::max(block_best, dots[k]);
    }
    if (block_best > best_dot) {
      best_dot = block_best;
      for (int k = 0; k < 8; ++k) {
        if (dots[k] == block_best) {
          best = block + k;
          break;
        }
      }
    }
  }
  return T.apply(Vec3(x[best], y[best], z[best]));
}

// Largest projection of A (posed by T) on the world direction d.
double support_value(const ConvexSpec& A, const Transform& T, const Vec3& d) {
  const Vec3 local = T.R.transpose() * d;
  if (A.climb) return A.vertices[climb_support(A, local, axis_start(A, local))].dot(local) + d.dot(T.t);
  const double lx = local.x(), ly = local.y(), lz = local.z();
  const int n = A.soa_stride;
  const double *x = A.soa.data(), *y = x + n, *z = y + n;
  double best = -std::numeric_limits<double>::infinity();
#pragma omp simd reduction(max : best)
  for (int i = 0; i < n; ++i) best = std::max(best, x[i] * lx + y[i] * ly + z[i] * lz);
  return best + d.dot(T.t);
}

// A simplex of up to four points of the Minkowski difference A - B.
struct Simplex {
  Vec3 p[4];
  int n = 0;
};

// Closest point to the origin of segment ab; reduces s to the points that span it. The points
// are taken by value: they are usually s's own, which the reduction overwrites.
Vec3 closest_on_segment(const Vec3 a, const Vec3 b, Simplex& s) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? -a.dot(ab) / len2 : 0.0;
  if (t <= 0) {
    s.p[0] = a, s.n = 1;
    return a;
  }
  if (t >= 1) {
    s.p[0] = b, s.n = 1;
    return b;
  }
  s.p[0] = a, s.p[1] = b, s.n = 2;
  return a + t * ab;
}

// Closest point to the origin of triangle abc (Ericson 5.1.5 with p at the origin); reduces s
// to the vertices of the feature (vertex, edge or face) it lies on.
Vec3 closest_on_triangle(const Vec3 a, const Vec3 b, const Vec3 c, Simplex& s) {
  const Vec3 ab = b - a, ac = c - a, ap = -a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    s.p[0] = a, s.n = 1;
    return a;
  }
  const Vec3 bp = -b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) {
    s.p[0] = b, s.n = 1;
    return b;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    s.p[0] = a, s.p[1] = b, s.n = 2;
    return a + v * ab;
  }
  const Vec3 cp = -c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) {
    s.p[0] = c, s.n = 1;
    return c;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    s.p[0] = a, s.p[1] = c, s.n = 2;
    return a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    s.p[0] = b, s.p[1] = c, s.n = 2;
    return b + w * (c - b);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) {
    // A degenerate (flat) triangle: its closest point lies on one of its edges.
    Simplex e1{}, e2{}, e3{};  // zeroed: each is copied whole, its unused points too
    const Vec3 x1 = closest_on_segment(a, b, e1), x2 = closest_on_segment(b, c, e2), x3 = closest_on_segment(a, c, e3);
    const double n1 = x1.squaredNorm(), n2 = x2.squaredNorm(), n3 = x3.squaredNorm();
    if (n1 <= n2 && n1 <= n3) return s = e1, x1;
    if (n2 <= n3) return s = e2, x2;
    return s = e3, x3;
  }
  const double v = vb / sum, w = vc / sum;
  s.p[0] = a, s.p[1] = b, s.p[2] = c, s.n = 3;
  return a + ab * v + ac * w;
}

// Whether the origin and d lie on opposite sides of plane abc (or d on it: a flat tetrahedron).
bool origin_outside_face(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const Vec3 n = (b - a).cross(c - a);
  const double so = -a.dot(n), sd = (d - a).dot(n);
  return so * sd <= 0 || std::abs(sd) <= 1e-14 * n.norm() * (d - a).norm();
}

// Closest point to the origin of the tetrahedron s.p[0..3] (Ericson 5.1.6); reduces s. Sets
// inside when the origin lies within it.
Vec3 closest_on_tetrahedron(Simplex& s, bool& inside) {
  const Vec3 a = s.p[0], b = s.p[1], c = s.p[2], d = s.p[3];
  inside = true;
  Vec3 best = Vec3::Zero();
  double best2 = std::numeric_limits<double>::infinity();
  Simplex best_s;
  const Vec3 faces[4][4] = {{a, b, c, d}, {a, c, d, b}, {a, d, b, c}, {b, d, c, a}};
  for (const auto& f : faces) {
    if (!origin_outside_face(f[0], f[1], f[2], f[3])) continue;
    inside = false;
    Simplex t;
    const Vec3 x = closest_on_triangle(f[0], f[1], f[2], t);
    const double x2 = x.squaredNorm();
    if (x2 < best2) best2 = x2, best = x, best_s = t;
  }
  if (!inside) s = best_s;
  return best;
}

// GJK on A - B; v ends as the last search direction (see convex_distance).
double convex_distance_search(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB,
                              double stop_above, double stop_at_or_below, Vec3& v, const Vec3* warm) {
  // Start from one point of A - B; the simplex always holds the points v is closest on, so
  // that every step can only bring v closer to the origin.
  Simplex s;
  // Each body's last support vertex: the next direction is near the last, so is its answer.
  int hint_a = -1, hint_b = -1;
  v = warm ? Vec3(support(A, TA, -*warm, &hint_a) - support(B, TB, *warm, &hint_b))
           : Vec3(TA.apply(A.vertices[0]) - TB.apply(B.vertices[0]));
  s.p[0] = v, s.n = 1;
  double dist2 = v.squaredNorm();
  for (int iteration = 0; iteration < 128; ++iteration) {
    if (dist2 <= 1e-24) return 0.0;
    const Vec3 w = support(A, TA, -v, &hint_a) - support(B, TB, v, &hint_b);
    const double vw = v.dot(w);
    // |v| bounds the distance from above and v.w / |v| from below.
    if (vw > 0 && vw * vw > stop_above * stop_above * dist2) return vw / std::sqrt(dist2);
    const double dist = std::sqrt(dist2);
    if (dist2 - vw <= 1e-9 * dist) return dist;
    bool repeated = false;
    for (int i = 0; i < s.n; ++i) repeated |= s.p[i] == w;
    if (repeated) return dist;
    s.p[s.n++] = w;
    Vec3 next;
    if (s.n == 2) {
      next = closest_on_segment(s.p[0], s.p[1], s);
    } else if (s.n == 3) {
      next = closest_on_triangle(s.p[0], s.p[1], s.p[2], s);
    } else {
      bool inside = false;
      next = closest_on_tetrahedron(s, inside);
      if (inside) return 0.0;
    }
    const double next2 = next.squaredNorm();
    // Rounding can stall the descent; the best point so far is then the answer.
    if (next2 >= dist2) return dist;
    v = next, dist2 = next2;
    if (std::sqrt(dist2) <= stop_at_or_below) return std::sqrt(dist2);
  }
  return std::sqrt(dist2);
}

}  // namespace

double convex_distance(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB,
                       double stop_above, double stop_at_or_below, Vec3* direction, const Vec3* warm) {
  Vec3 last;
  const double d = convex_distance_search(A, TA, B, TB, stop_above, stop_at_or_below, last, warm);
  if (direction) *direction = last;
  return d;
}

double convex_gap_along(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB,
                        const Vec3& d) {
  return -support_value(A, TA, -d) - support_value(B, TB, d);
}

double convex_signed_distance(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB) {
  const double reach = A.margin + B.margin;
  const double d = convex_distance(A, TA, B, TB, std::numeric_limits<double>::infinity(), -1.0);
  if (d > 0) return d - reach;
  // Interpenetrating polytopes: the smallest overlap along a face normal of either.
  double depth = std::numeric_limits<double>::infinity();
  for (const Vec3& n : A.normals) {
    const Vec3 w = TA.R * n;
    depth = std::min(depth, support_value(A, TA, w) + support_value(B, TB, -w));
  }
  for (const Vec3& n : B.normals) {
    const Vec3 w = TB.R * n;
    depth = std::min(depth, support_value(B, TB, w) + support_value(A, TA, -w));
  }
  return -std::max(depth, 0.0) - reach;
}

bool convex_boxes_apart(const ConvexSpec& A, const Transform& TA, const ConvexSpec& B, const Transform& TB) {
  // B's box in A's box frame: rotation R = RA^T RB, centre offset t.
  const Mat3 R = TA.R.transpose() * TB.R;
  const Vec3 t = TA.R.transpose() * (TB.apply(B.box_centre) - TA.apply(A.box_centre));
  // Slightly widened absolute rotation, so that near-parallel edges give no false separation.
  const Mat3 AR = R.cwiseAbs().array() + 1e-12;
  const Vec3 &a = A.box_half, &b = B.box_half;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(t[i]) > a[i] + AR.row(i).dot(b)) return true;
  }
  for (int j = 0; j < 3; ++j) {
    if (std::abs(t.dot(R.col(j))) > AR.col(j).dot(a) + b[j]) return true;
  }
  for (int i = 0; i < 3; ++i) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    for (int j = 0; j < 3; ++j) {
      const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra = a[i1] * AR(i2, j) + a[i2] * AR(i1, j);
      const double rb = b[j1] * AR(i, j2) + b[j2] * AR(i, j1);
      if (std::abs(t[i2] * R(i1, j) - t[i1] * R(i2, j)) > ra + rb) return true;
    }
  }
  return false;
}

double convex_box_bottom(const ConvexSpec& A, const Transform& T) {
  const Vec3 c = T.apply(A.box_centre);
  return c.z() - T.R.row(2).cwiseAbs().dot(A.box_half);
}

double convex_height_above(const ConvexSpec& A, const Transform& T, double height) {
  return -support_value(A, T, Vec3(0, 0, -1)) - A.margin - height;
}

}  // namespace armada::detail
