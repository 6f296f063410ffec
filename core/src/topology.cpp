// Topology filling: free-end re-attachment, and Gauss-Newton / FABRIK for
// the runs of unknown links that lead to known ones.
#include "linktrack/topology.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "linktrack/error.h"

namespace linktrack {

namespace {

constexpr double kDeg = M_PI / 180.0;

void check_size(size_t got, int n, const char* fn, const char* field) {
  if (static_cast<int>(got) != n)
    throw FormatError(std::string(fn) + ": " + field + " has " + std::to_string(got) + " entries, the arm has " +
                      std::to_string(n) + " links");
}

// `d` moved into the cone of half-angle max_rad about `ref` (both unit):
// the nearest direction on the cone's surface when outside.
Eigen::Vector3d clamp_to_cone(const Eigen::Vector3d& ref, const Eigen::Vector3d& d, double max_rad) {
  if (max_rad >= M_PI) return d;
  const double c = ref.dot(d), cmax = std::cos(max_rad);
  if (c >= cmax) return d;
  Eigen::Vector3d perp = d - c * ref;
  double n = perp.norm();
  if (n < 1e-12) {  // d opposite ref: any side will do
    perp = ref.unitOrthogonal();
    n = 1.0;
  }
  return cmax * ref + std::sin(max_rad) * (perp / n);
}

// The filled rotation: the minimal rotation from the start posture's axis
// onto the new axis, applied to the start rotation (keeps its roll).
Eigen::Matrix3d rotation_onto(const Link& link, const Pose& start, const Eigen::Vector3d& axis_world) {
  const Eigen::Vector3d a_start = start.linear() * link.axis();
  return rotation_between(a_start, axis_world) * start.linear();
}

Pose attach(const Link& link, const Eigen::Matrix3d& R, const Eigen::Vector3d& proximal_world) {
  Pose T = Pose::Identity();
  T.linear() = R;
  T.translation() = proximal_world - R * link.proximal;
  return T;
}

// The links of one unknown group that lead to known links ("active"),
// solved for their axes. The state is one unit axis per link; the joint
// points follow by chaining from the group's anchor. Each iteration tries a
// damped Gauss-Newton step on the target gaps (minimum-norm: the smallest
// change of the axes, so the start posture's shape is kept where the
// targets allow; quadratic convergence where FABRIK crawls, e.g. nearly
// straight runs) and falls back to a FABRIK backward/forward pass pair
// when the step does not reduce the gaps (far targets, saturated cones).
class GroupSolver {
 public:
  GroupSolver(const Arm& arm, const std::vector<bool>& known, const std::vector<Pose>& T,
              const std::vector<int>& chain, const std::vector<int>& targets, const std::vector<char>& active)
      : arm_(arm), known_(known), T_(T), chain_(chain), targets_(targets), active_(active) {
    const int n = arm.num_links();
    P_.resize(n), D_.resize(n), A_.resize(n), col_.assign(n, -1);
    for (size_t c = 0; c < chain.size(); ++c) {
      const int i = chain[c];
      A_[i] = T[i].linear() * link(i).axis();
      col_[i] = static_cast<int>(2 * c);
      scale_ += link(i).length() * link(i).length();
    }
    for (int k : targets) {
      goal_.push_back(T[k] * link(k).proximal);
      std::vector<int> path;
      for (int i = arm.parent_link(k); i >= 0 && active[i]; i = arm.parent_link(i)) path.push_back(i);
      paths_.push_back(path);
    }
    chain_points();
  }

  // From the start posture; when that ends short of the targets (a basin
  // that the cones close off), once more from a nearly straight posture
  // (every axis from the group's anchor towards its targets, bent by
  // alternate 10 degree turns: a chain pointing exactly at its target gives
  // neither FABRIK nor Gauss-Newton a direction to bend), keeping the better.
  void solve(const FillParams& params) {
    iterate(params);
    if (max_gap() <= params.tolerance_m) return;
    const auto first = A_;
    const double first_gap = max_gap();
    int turn = 0;
    for (int i : chain_) {
      Eigen::Vector3d goal = Eigen::Vector3d::Zero();
      for (size_t t = 0; t < targets_.size(); ++t)
        if (std::find(paths_[t].begin(), paths_[t].end(), i) != paths_[t].end()) goal += goal_[t];
      const Eigen::Vector3d a = (goal / count_targets(i) - anchor(chain_.front())).normalized();
      if (!a.allFinite()) continue;
      const double angle = (turn++ % 2 ? -10.0 : 10.0) * kDeg;
      A_[i] = Eigen::AngleAxisd(angle, a.unitOrthogonal()) * a;
    }
    chain_points();
    iterate(params);
    if (max_gap() >= first_gap) {
      A_ = first;
      chain_points();
    }
  }

  const Eigen::Vector3d& axis(int i) const { return A_[i]; }
  const Eigen::Vector3d& proximal(int i) const { return P_[i]; }

 private:
  int count_targets(int i) const {
    int k = 0;
    for (const auto& path : paths_) k += std::find(path.begin(), path.end(), i) != path.end();
    return k;
  }
  void iterate(const FillParams& params) {
    clamp_cones();  // the start inside the cones even when it reaches the targets
    chain_points();
    double e = error2(), lambda = 1e-4 * scale_;
    for (int it = 0; it < params.iterations && max_gap() > params.tolerance_m; ++it) {
      const auto saved = A_;
      const bool gn = gauss_newton_step(lambda);
      const double e_gn = gn ? error2() : e;
      if (gn && e_gn < 0.25 * e) {  // the step works: keep going with less damping
        e = e_gn;
        lambda = std::max(0.1 * lambda, 1e-12 * scale_);
        continue;
      }
      // A poor step (far target, or cones clipping it): compare with a FABRIK pass from the same start.
      const auto gn_axes = A_;
      A_ = saved;
      chain_points();
      fabrik_pass();
      const double e_fabrik = error2();
      if (gn && e_gn < e_fabrik && e_gn < e) {
        A_ = gn_axes;
        chain_points();
        e = e_gn;
        lambda = std::max(0.1 * lambda, 1e-12 * scale_);
      } else {
        e = e_fabrik;
        lambda = std::min(10 * lambda, 1e-3 * scale_);  // capped: Gauss-Newton stays worth trying
      }
    }
    // FABRIK's forward pass leaves the known children's cones alone: end inside all cones.
    clamp_cones();
    chain_points();
  }

  const Link& link(int i) const { return arm_.links()[i]; }
  double bend_rad(int child) const { return arm_.joints()[arm_.parent_joint(child)].max_bend_deg * kDeg; }
  Eigen::Vector3d axis_of(int i) const { return active_[i] ? A_[i] : Eigen::Vector3d(T_[i].linear() * link(i).axis()); }
  Eigen::Vector3d anchor(int i) const {
    const int p = arm_.parent_link(i);
    if (p < 0) return arm_.base_world();
    return active_[p] ? D_[p] : Eigen::Vector3d(T_[p] * link(p).distal);
  }
  void chain_points() {
    for (int i : chain_) {
      P_[i] = anchor(i);
      D_[i] = P_[i] + link(i).length() * A_[i];
    }
  }
  // Each axis into the cones of its known children and its parent's, by
  // alternating projections (a few rounds; the parent's cone is applied last
  // and always holds: a filled link never bends past its parent's joint).
  void clamp_cones() {
    for (int i : chain_) {
      Eigen::Vector3d a = A_[i];
      const int p = arm_.parent_link(i);
      for (int round = 0; round < 8; ++round) {
        bool inside = true;
        for (int jk : arm_.child_joints(i)) {
          const int c = arm_.joints()[jk].child;
          if (!known_[c]) continue;
          const Eigen::Vector3d b = clamp_to_cone(axis_of(c), a, bend_rad(c));
          inside = inside && (b - a).squaredNorm() < 1e-24;
          a = b;
        }
        if (p >= 0) {
          const Eigen::Vector3d b = clamp_to_cone(axis_of(p), a, bend_rad(i));
          inside = inside && (b - a).squaredNorm() < 1e-24;
          a = b;
        }
        if (inside) break;
      }
      A_[i] = a;
    }
  }
  double error2() const {
    double e = 0;
    for (size_t t = 0; t < targets_.size(); ++t) e += (D_[arm_.parent_link(targets_[t])] - goal_[t]).squaredNorm();
    return e;
  }
  double max_gap() const {
    double e = 0;
    for (size_t t = 0; t < targets_.size(); ++t)
      e = std::max(e, (D_[arm_.parent_link(targets_[t])] - goal_[t]).norm());
    return e;
  }
  // Target gap r_t = D(parent of t) - goal_t = anchor + sum over its path of L_j a_j - goal_t;
  // a_j moves in its tangent plane: a_j + B_j delta_j, so dr_t/d delta_j = L_j B_j.
  // The step is the minimum-norm solution of J delta = -r. A cone on whose
  // surface a link sits (its parent's, a known child's) and that the step
  // would cross becomes an equality: the linearised cosine between the two
  // axes, c = a . a_ref - cos(limit), is held at 0 (both axes move when the
  // parent is solved too). Without this active set the clamp undoes most
  // of the step and the iteration crawls.
  bool gauss_newton_step(double lambda) {
    const int m = static_cast<int>(targets_.size()), c = static_cast<int>(2 * chain_.size());
    std::vector<Eigen::Matrix<double, 3, 2>> B(arm_.num_links());
    for (int i : chain_) {
      const Eigen::Vector3d e1 = A_[i].unitOrthogonal();
      B[i].col(0) = e1;
      B[i].col(1) = A_[i].cross(e1);
    }
    // Cones the links sit on: value c and gradient row over the deltas.
    struct Cone {
      double value;
      Eigen::RowVectorXd grad;
    };
    std::vector<Cone> cones;
    auto add_cone = [&](int i, int ref, double limit) {
      const Eigen::Vector3d u = axis_of(ref);
      const double value = A_[i].dot(u) - std::cos(limit);
      if (value > 1e-6) return;  // well inside
      Cone k{value, Eigen::RowVectorXd::Zero(c)};
      k.grad.segment<2>(col_[i]) = (B[i].transpose() * u).transpose();
      if (active_[ref]) k.grad.segment<2>(col_[ref]) = (B[ref].transpose() * A_[i]).transpose();
      cones.push_back(std::move(k));
    };
    for (int i : chain_) {
      const int p = arm_.parent_link(i);
      if (p >= 0) add_cone(i, p, bend_rad(i));
      for (int jk : arm_.child_joints(i)) {
        const int k = arm_.joints()[jk].child;
        if (known_[k]) add_cone(i, k, bend_rad(k));
      }
    }
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(3 * m, c);
    Eigen::VectorXd r(3 * m);
    for (int t = 0; t < m; ++t) {
      r.segment<3>(3 * t) = D_[arm_.parent_link(targets_[t])] - goal_[t];
      for (int j : paths_[t]) J.block<3, 2>(3 * t, col_[j]) = link(j).length() * B[j];
    }
    std::vector<char> held(cones.size(), 0);
    Eigen::VectorXd delta;
    for (int pass = 0; pass < 4; ++pass) {
      int h = 0;
      for (char x : held) h += x;
      Eigen::MatrixXd A(3 * m + h, c);
      Eigen::VectorXd b(3 * m + h);
      A.topRows(3 * m) = J;
      b.head(3 * m) = -r;
      for (size_t k = 0, row = 3 * m; k < cones.size(); ++k)
        if (held[k]) A.row(row) = cones[k].grad, b[row++] = -cones[k].value;
      const Eigen::MatrixXd M = A * A.transpose() + lambda * Eigen::MatrixXd::Identity(A.rows(), A.rows());
      delta = A.transpose() * M.ldlt().solve(b);
      if (!delta.allFinite()) return false;
      bool more = false;
      for (size_t k = 0; k < cones.size(); ++k)
        if (!held[k] && cones[k].value + cones[k].grad.dot(delta) < 0) held[k] = 1, more = true;  // would cross
      if (!more) break;
    }
    for (int i : chain_) A_[i] = (A_[i] + B[i] * delta.segment<2>(col_[i])).normalized();
    clamp_cones();
    chain_points();
    return true;
  }
  // Backward: from the tips, each distal point onto the mean of what follows
  // (the known links' proximal points, the active children's new proximal
  // points), each axis inside its children's cones. Forward: from the root,
  // each proximal point back onto its anchor, each axis inside its parent's cone.
  void fabrik_pass() {
    for (auto r = chain_.rbegin(); r != chain_.rend(); ++r) {
      const int i = *r;
      Eigen::Vector3d goal = Eigen::Vector3d::Zero();
      int count = 0;
      for (int jk : arm_.child_joints(i)) {
        const int c = arm_.joints()[jk].child;
        if (known_[c]) goal += T_[c] * link(c).proximal, ++count;
        else if (active_[c]) goal += P_[c], ++count;
      }
      D_[i] = goal / count;
      Eigen::Vector3d a = (D_[i] - P_[i]).normalized();
      if (!a.allFinite()) a = A_[i];
      for (int jk : arm_.child_joints(i)) {
        const int c = arm_.joints()[jk].child;
        if (known_[c] || active_[c]) a = clamp_to_cone(axis_of(c), a, bend_rad(c));
      }
      A_[i] = a;
      P_[i] = D_[i] - link(i).length() * a;
    }
    for (int i : chain_) {
      P_[i] = anchor(i);
      Eigen::Vector3d a = (D_[i] - P_[i]).normalized();
      if (!a.allFinite()) a = A_[i];
      const int p = arm_.parent_link(i);
      if (p >= 0) a = clamp_to_cone(axis_of(p), a, bend_rad(i));
      A_[i] = a;
      D_[i] = P_[i] + link(i).length() * a;
    }
  }

  const Arm& arm_;
  const std::vector<bool>& known_;
  const std::vector<Pose>& T_;
  const std::vector<int>& chain_;
  const std::vector<int>& targets_;
  const std::vector<char>& active_;
  std::vector<Eigen::Vector3d> P_, D_, A_, goal_;
  std::vector<std::vector<int>> paths_;
  std::vector<int> col_;
  double scale_ = 0;
};

}  // namespace

void fill_topology(const Arm& arm, const std::vector<bool>& known, const std::vector<Pose>& predicted,
                   std::vector<Pose>& T, const FillParams& params) {
  const int n = arm.num_links();
  check_size(known.size(), n, "fill_topology", "known");
  check_size(predicted.size(), n, "fill_topology", "predicted");
  check_size(T.size(), n, "fill_topology", "T_world_link");
  if (params.iterations < 0) throw FormatError("FillParams.iterations: must be >= 0");
  if (!(params.tolerance_m >= 0)) throw FormatError("FillParams.tolerance_m: must be >= 0");

  const auto& links = arm.links();
  const auto& joints = arm.joints();
  std::vector<bool> final_pose(known.begin(), known.end());

  // Free-end rule for link i given its parent's final pose: the predicted
  // rotation relative to the parent, carried by the parent's new pose (so
  // the bend, and the twist that the next bend depends on, are kept), the
  // axis brought inside the joint cone if the prediction was outside it.
  auto place_free = [&](int i) {
    const int p = arm.parent_link(i);
    Eigen::Matrix3d R = predicted[i].linear();  // the mount does not move
    Eigen::Vector3d at = arm.base_world();
    if (p >= 0) {
      R = T[p].linear() * predicted[p].linear().transpose() * predicted[i].linear();
      at = T[p] * links[p].distal;
      const Eigen::Vector3d a = R * links[i].axis();
      const Eigen::Vector3d a_in =
          clamp_to_cone(T[p].linear() * links[p].axis(), a, joints[arm.parent_joint(i)].max_bend_deg * kDeg);
      R = rotation_between(a, a_in) * R;
    }
    T[i] = attach(links[i], R, at);
  };

  for (int root : arm.order()) {
    if (final_pose[root]) continue;
    // The group of unknown links hanging from root's parent (root's parent
    // is final: links are visited parents first and whole groups are filled
    // at once), in base-to-tip order, and the known links that follow it.
    std::vector<int> group{root};
    std::vector<int> targets;  // known links whose parent is in the group
    for (size_t q = 0; q < group.size(); ++q)
      for (int jk : arm.child_joints(group[q])) {
        const int c = joints[jk].child;
        (known[c] ? targets : group).push_back(c);
      }

    // Start: every group link at its free-end posture.
    for (int i : group) place_free(i);

    if (!targets.empty()) {
      // Which group links lead to a target (the others are a free branch).
      std::vector<char> in_group(n, 0), active(n, 0);
      for (int i : group) in_group[i] = 1;
      for (int k : targets)
        for (int i = arm.parent_link(k); i >= 0 && in_group[i] && !active[i]; i = arm.parent_link(i)) active[i] = 1;
      std::vector<int> chain;  // active links, parents first
      for (int i : group)
        if (active[i]) chain.push_back(i);
      GroupSolver solver(arm, known, T, chain, targets, active);
      solver.solve(params);
      // Roll: the minimal rotation from the start (predicted, re-attached) axis onto the solved one.
      for (int i : chain) T[i] = attach(links[i], rotation_onto(links[i], T[i], solver.axis(i)), solver.proximal(i));
      // Free branches of the group follow their (moved) parents.
      for (int i : group)
        if (!active[i]) place_free(i);
    }
    for (int i : group) final_pose[i] = true;
  }
}

std::vector<double> joint_gaps(const Arm& arm, const std::vector<Pose>& T) {
  check_size(T.size(), arm.num_links(), "joint_gaps", "T_world_link");
  std::vector<double> out;
  for (const Joint& j : arm.joints())
    out.push_back((T[j.parent] * arm.links()[j.parent].distal - T[j.child] * arm.links()[j.child].proximal).norm());
  return out;
}

std::vector<double> joint_bends_deg(const Arm& arm, const std::vector<Pose>& T) {
  check_size(T.size(), arm.num_links(), "joint_bends_deg", "T_world_link");
  std::vector<double> out;
  for (const Joint& j : arm.joints()) {
    const Eigen::Vector3d a = T[j.parent].linear() * arm.links()[j.parent].axis();
    const Eigen::Vector3d b = T[j.child].linear() * arm.links()[j.child].axis();
    // atan2 of sine and cosine: accurate at small angles, where acos is not.
    out.push_back(std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg);
  }
  return out;
}

double mount_gap(const Arm& arm, const std::vector<Pose>& T) {
  check_size(T.size(), arm.num_links(), "mount_gap", "T_world_link");
  const int b = arm.base_link();
  return (T[b] * arm.links()[b].proximal - arm.base_world()).norm();
}

int enforce_joint_limits(const Arm& arm, std::vector<Pose>& T) {
  check_size(T.size(), arm.num_links(), "enforce_joint_limits", "T_world_link");
  int turned = 0;
  for (int c : arm.order()) {
    const int p = arm.parent_link(c);
    if (p < 0) continue;
    const Link& link = arm.links()[c];
    const Eigen::Vector3d ref = T[p].linear() * arm.links()[p].axis(), a = T[c].linear() * link.axis();
    const Eigen::Vector3d in = clamp_to_cone(ref, a, arm.joints()[arm.parent_joint(c)].max_bend_deg * kDeg);
    // Round-off from an earlier turn leaves a link a hair outside its cone: not a turn.
    if ((in - a).squaredNorm() < 1e-24) continue;
    // Turn c and everything hanging from it rigidly about c's proximal point.
    const Pose turn = rotation_about(rotation_between(a, in), T[c] * link.proximal);
    for (int i : arm.subtree(c)) T[i] = turn * T[i];
    ++turned;
  }
  return turned;
}

}  // namespace linktrack
