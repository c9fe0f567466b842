// Uses the installed library: FK of the UR5 and a two-arm collision check. Exits non-zero on
// a wrong answer.
#include <armada/collision/collision_checker.hpp>

#include <cmath>
#include <cstdio>

int main() {
  using namespace armada;
  const ArmModel& ur5 = ArmModel::ur5();
  const Pose ee = end_effector_pose(ur5, Transform::identity(), JointVector::Zero());
  Pose a, b;
  a << 0, 0, 0, 0, 0, 0, 1;
  b << 0.05, 0, 0, 0, 0, 0, 1;
  auto checker = make_collision_checker(Team({a, b}));
  TeamConfiguration Q(2, kDof);
  Q.row(0) = Q.row(1) = ur5.home().transpose();
  const bool hit = checker->in_collision(Q);
  std::printf("ee at q=0: (%.5f, %.5f, %.5f); overlapping arms collide: %s\n", ee[0], ee[1], ee[2],
              hit ? "yes" : "no");
  const bool ok = std::abs(ee[0] - 0.81725) < 1e-9 && hit;
  return ok ? 0 : 1;
}
