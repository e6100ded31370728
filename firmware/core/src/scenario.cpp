// Start-up scenario loader (see mic/scenario.hpp). Built with
// TOML_EXCEPTIONS=0: every failure is a returned message, never a throw.
#include "mic/scenario.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <filesystem>
#include <sstream>
#include <vector>

namespace mic {
namespace {

namespace fs = std::filesystem;

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

struct LoadError {
  std::string message;
};

// Tables merge recursively; everything else in `over` replaces `base`.
void deep_merge(toml::table& base, const toml::table& over) {
  for (const auto& [key, node] : over) {
    if (const toml::table* ot = node.as_table()) {
      if (toml::table* bt = base.get_as<toml::table>(key)) {
        deep_merge(*bt, *ot);
        continue;
      }
    }
    base.insert_or_assign(key, node);
  }
}

bool load_merged(const fs::path& path, int depth, toml::table& out, std::vector<std::string>& chain,
                 std::string& err) {
  if (depth > 8) {
    err = path.string() + ": `extends` nested deeper than 8 files (a cycle?)";
    return false;
  }
  chain.push_back(path.string());
  toml::parse_result res = toml::parse_file(path.string());
  if (!res) {
    std::ostringstream os;
    os << path.string() << ":" << res.error().source().begin.line << ": TOML parse error: "
       << res.error().description();
    err = os.str();
    return false;
  }
  toml::table tbl = std::move(res).table();
  if (const toml::node* ext = tbl.get("extends")) {
    const auto s = ext->value<std::string>();
    if (!s) {
      err = path.string() + ": key 'extends': expected a string (file name of the base scenario)";
      return false;
    }
    std::string base_name = *s;  // as plant_sim/scenario.py: ".toml" may be omitted
    if (base_name.size() < 5 || base_name.compare(base_name.size() - 5, 5, ".toml") != 0) base_name += ".toml";
    const fs::path base_path = fs::path(base_name).is_absolute() ? fs::path(base_name) : path.parent_path() / base_name;
    toml::table base;
    if (!load_merged(base_path, depth + 1, base, chain, err)) return false;
    tbl.erase("extends");
    deep_merge(base, tbl);
    out = std::move(base);
  } else {
    out = std::move(tbl);
  }
  return true;
}

class Reader {
 public:
  Reader(const toml::table& root, std::string top) : root_(root), top_(std::move(top)) {}

  [[nodiscard]] const std::string& error() const { return error_; }
  [[nodiscard]] bool failed() const { return !error_.empty(); }

  const toml::node* node(const toml::table& t, const std::string& table_name, const std::string& key) {
    if (failed()) return nullptr;
    const toml::node* n = t.get(key);
    if (!n) fail(nullptr, table_name, key, "missing");
    return n;
  }

  const toml::table* table(const std::string& name) {
    if (failed()) return nullptr;
    // dotted names: "object.momentum_source"
    const toml::table* t = &root_;
    std::string part;
    std::istringstream is(name);
    while (std::getline(is, part, '.')) {
      const toml::node* n = t->get(part);
      if (!n) {
        fail(nullptr, name, "", "missing table");
        return nullptr;
      }
      t = n->as_table();
      if (!t) {
        fail(n, name, "", "expected a table");
        return nullptr;
      }
    }
    return t;
  }

  double number(const toml::table& t, const std::string& tn, const std::string& key) {
    const toml::node* n = node(t, tn, key);
    if (!n) return 0.0;
    return as_number(*n, tn, key);
  }

  double positive(const toml::table& t, const std::string& tn, const std::string& key) {
    const double v = number(t, tn, key);
    if (!failed() && !(v > 0.0)) fail(t.get(key), tn, key, "must be > 0 (got " + fmt(v) + ")");
    return v;
  }

  double non_negative(const toml::table& t, const std::string& tn, const std::string& key) {
    const double v = number(t, tn, key);
    if (!failed() && !(v >= 0.0)) fail(t.get(key), tn, key, "must be >= 0 (got " + fmt(v) + ")");
    return v;
  }

  long integer(const toml::table& t, const std::string& tn, const std::string& key) {
    const toml::node* n = node(t, tn, key);
    if (!n) return 0;
    if (const auto* i = n->as_integer()) return static_cast<long>(i->get());
    fail(n, tn, key, std::string("expected an integer, got ") + type_name(*n));
    return 0;
  }

  std::string string(const toml::table& t, const std::string& tn, const std::string& key) {
    const toml::node* n = node(t, tn, key);
    if (!n) return {};
    if (const auto* s = n->as_string()) return s->get();
    fail(n, tn, key, std::string("expected a string, got ") + type_name(*n));
    return {};
  }

  bool boolean(const toml::table& t, const std::string& tn, const std::string& key) {
    const toml::node* n = node(t, tn, key);
    if (!n) return false;
    if (const auto* b = n->as_boolean()) return b->get();
    fail(n, tn, key, std::string("expected a boolean, got ") + type_name(*n));
    return false;
  }

  /// Array of numbers of exactly `len` entries (len < 0: any length >= 1).
  std::vector<double> numbers(const toml::table& t, const std::string& tn, const std::string& key, int len) {
    std::vector<double> v;
    const toml::node* n = node(t, tn, key);
    if (!n) return v;
    const toml::array* a = n->as_array();
    if (!a) {
      fail(n, tn, key, std::string("expected an array of numbers, got ") + type_name(*n));
      return v;
    }
    if ((len >= 0 && a->size() != static_cast<std::size_t>(len)) || (len < 0 && a->empty())) {
      fail(n, tn, key,
           "expected " + (len >= 0 ? std::to_string(len) : std::string("at least 1")) + " entries, got " +
               std::to_string(a->size()));
      return v;
    }
    for (const toml::node& e : *a) {
      v.push_back(as_number(e, tn, key));
      if (failed()) break;
    }
    return v;
  }

  void fail(const toml::node* n, const std::string& tn, const std::string& key, const std::string& what) {
    if (failed()) return;
    std::string file = top_;
    std::string line;
    if (n && n->source().path) {
      file = *n->source().path;
      line = ":" + std::to_string(n->source().begin.line);
    }
    const std::string full = key.empty() ? tn : tn + "." + key;
    error_ = file + line + ": key '" + full + "': " + what;
  }

  static std::string fmt(double v) {
    std::ostringstream os;
    os << v;
    return os.str();
  }

 private:
  double as_number(const toml::node& n, const std::string& tn, const std::string& key) {
    double v = 0.0;
    if (const auto* f = n.as_floating_point()) {
      v = f->get();
    } else if (const auto* i = n.as_integer()) {
      v = static_cast<double>(i->get());
    } else {
      fail(&n, tn, key, std::string("expected a number, got ") + type_name(n));
      return 0.0;
    }
    if (!std::isfinite(v)) fail(&n, tn, key, "must be finite");
    return v;
  }

  static const char* type_name(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::string: return "a string";
      case toml::node_type::integer: return "an integer";
      case toml::node_type::floating_point: return "a float";
      case toml::node_type::boolean: return "a boolean";
      case toml::node_type::array: return "an array";
      case toml::node_type::table: return "a table";
      default: return "a date/time";
    }
  }

  const toml::table& root_;
  std::string top_;
  std::string error_;
};

}  // namespace

ScenarioResult load_scenario(const std::string& path) {
  ScenarioResult r;
  toml::table root;
  std::vector<std::string> chain;
  std::string err;
  if (!fs::exists(path)) {
    r.error = path + ": scenario file not found";
    return r;
  }
  if (!load_merged(fs::path(path), 0, root, chain, err)) {
    r.error = err;
    return r;
  }
  std::string top = path;
  if (chain.size() > 1) {
    top += " (merged with";
    for (std::size_t i = 1; i < chain.size(); ++i) top += " " + chain[i];
    top += ")";
  }
  Reader rd(root, top);
  ControllerConfig& c = r.config;

  if (const toml::table* t = rd.table("scenario")) {
    r.name = rd.string(*t, "scenario", "name");
    if (t->get("duration_s") != nullptr) r.duration_s = rd.positive(*t, "scenario", "duration_s");
  }

  if (const toml::table* t = rd.table("base")) {
    c.base_mass_kg = rd.positive(*t, "base", "mass_kg");
    c.base_inertia_kgm2 = rd.positive(*t, "base", "inertia_kgm2");
    c.base_initial_angle_rad = rd.number(*t, "base", "initial_angle_rad");
    const auto th = rd.numbers(*t, "base", "thrust_limit_N", 2);
    if (!rd.failed()) {
      if (!(th[0] > 0.0 && th[1] > 0.0)) rd.fail(t->get("thrust_limit_N"), "base", "thrust_limit_N", "must be > 0");
      c.thrust_limit_N = {th[0], th[1]};
    }
    c.base_torque_limit_Nm = rd.positive(*t, "base", "torque_limit_Nm");
  }

  int n_manip = 0;
  if (!rd.failed()) {
    const toml::node* an = root.get("appendage");
    const toml::array* arr = an ? an->as_array() : nullptr;
    if (!arr || arr->empty()) {
      rd.fail(an, "appendage", "", "expected a non-empty array of tables [[appendage]]");
    } else if (arr->size() > static_cast<std::size_t>(kMaxAppendages)) {
      rd.fail(an, "appendage", "", "more than kMaxAppendages = " + std::to_string(kMaxAppendages) + " entries");
    } else {
      c.n_appendages = static_cast<int>(arr->size());
      int dof = 3;
      for (std::size_t i = 0; i < arr->size() && !rd.failed(); ++i) {
        const std::string tn = "appendage[" + std::to_string(i) + "]";
        const toml::table* t = (*arr)[i].as_table();
        if (!t) {
          rd.fail(&(*arr)[i], tn, "", "expected a table");
          break;
        }
        AppendageConfig& a = c.appendage[i];
        r.appendage_name[i] = rd.string(*t, tn, "name");
        const std::string role = rd.string(*t, tn, "role");
        if (rd.failed()) break;
        if (role == "manipulator") {
          a.role = Role::kManipulator;
          ++n_manip;
        } else if (role == "antenna") {
          a.role = Role::kAntenna;
        } else {
          rd.fail(t->get("role"), tn, "role", "expected \"manipulator\" or \"antenna\", got \"" + role + "\"");
          break;
        }
        const std::string ee = rd.string(*t, tn, "end_effector");
        if (ee == "pivot") {
          a.end_effector = EndEffector::kPivot;
        } else if (ee == "rcc") {
          a.end_effector = EndEffector::kRcc;
        } else if (ee == "none") {
          a.end_effector = EndEffector::kNone;
        } else if (!rd.failed()) {
          rd.fail(t->get("end_effector"), tn, "end_effector", "expected \"pivot\", \"rcc\" or \"none\", got \"" + ee + "\"");
        }
        if (!rd.failed() && a.role == Role::kManipulator && a.end_effector == EndEffector::kNone)
          rd.fail(t->get("end_effector"), tn, "end_effector", "a manipulator needs \"pivot\" or \"rcc\"");
        if (!rd.failed() && a.role == Role::kAntenna && a.end_effector != EndEffector::kNone)
          rd.fail(t->get("end_effector"), tn, "end_effector", "an antenna has end_effector \"none\"");
        a.mount_radius_m = rd.non_negative(*t, tn, "mount_radius_m");
        a.mount_angle_rad = rd.number(*t, tn, "mount_angle_deg") * kDegToRad;
        const auto lr = rd.numbers(*t, tn, "link_r_m", -1);
        if (rd.failed()) break;
        const int nj = static_cast<int>(lr.size());
        if (nj > kMaxJointsPerAppendage) {
          rd.fail(t->get("link_r_m"), tn, "link_r_m",
                  "more than kMaxJointsPerAppendage = " + std::to_string(kMaxJointsPerAppendage) + " links");
          break;
        }
        dof += nj;
        if (dof > kMaxDof) {
          rd.fail(t->get("link_r_m"), tn, "link_r_m", "total degrees of freedom exceed kMaxDof = " + std::to_string(kMaxDof));
          break;
        }
        a.n_joints = nj;
        const auto ll = rd.numbers(*t, tn, "link_l_m", nj);
        const auto lm = rd.numbers(*t, tn, "link_mass_kg", nj);
        const auto li = rd.numbers(*t, tn, "link_inertia_kgm2", nj);
        const auto tl = rd.numbers(*t, tn, "joint_torque_limit_Nm", nj);
        const auto q0 = rd.numbers(*t, tn, "initial_joint_angle_rad", nj);
        if (rd.failed()) break;
        for (int k = 0; k < nj; ++k) {
          const auto uk = static_cast<std::size_t>(k);
          if (!(lr[uk] >= 0.0)) rd.fail(t->get("link_r_m"), tn, "link_r_m", "must be >= 0");
          if (!(ll[uk] >= 0.0)) rd.fail(t->get("link_l_m"), tn, "link_l_m", "must be >= 0");
          if (!(lm[uk] > 0.0)) rd.fail(t->get("link_mass_kg"), tn, "link_mass_kg", "must be > 0");
          if (!(li[uk] > 0.0)) rd.fail(t->get("link_inertia_kgm2"), tn, "link_inertia_kgm2", "must be > 0");
          if (!(tl[uk] > 0.0)) rd.fail(t->get("joint_torque_limit_Nm"), tn, "joint_torque_limit_Nm", "must be > 0");
          a.link_r_m[uk] = lr[uk];
          a.link_l_m[uk] = ll[uk];
          a.link_mass_kg[uk] = lm[uk];
          a.link_inertia_kgm2[uk] = li[uk];
          a.joint_torque_limit_Nm[uk] = tl[uk];
          a.initial_joint_angle_rad[uk] = q0[uk];
        }
      }
      if (!rd.failed() && n_manip > kMaxManipulators)
        rd.fail(an, "appendage", "", "more than kMaxManipulators manipulators");
    }
  }

  if (const toml::table* t = rd.table("object")) {
    c.object_mass_kg = rd.positive(*t, "object", "mass_kg");
    c.object_inertia_kgm2 = rd.positive(*t, "object", "inertia_kgm2");
    c.object_initial_angle_rad = rd.number(*t, "object", "initial_angle_rad");
    const auto g = rd.numbers(*t, "object", "grasp_offset_m", -1);
    if (!rd.failed()) {
      if (n_manip != 2) {
        rd.fail(t->get("grasp_offset_m"), "object", "grasp_offset_m",
                "the grasp layout (grasp 1 at -r_e1, grasp 2 at +r_e2 on the object's x axis) is defined for "
                "two manipulators; this scenario has " + std::to_string(n_manip));
      } else if (g.size() != 2) {
        rd.fail(t->get("grasp_offset_m"), "object", "grasp_offset_m", "expected 2 entries (one per manipulator)");
      } else if (!(g[0] > 0.0 && g[1] > 0.0)) {
        rd.fail(t->get("grasp_offset_m"), "object", "grasp_offset_m", "must be > 0");
      } else {
        c.grasp_point_m[0] = {-g[0], 0.0};
        c.grasp_point_m[1] = {g[1], 0.0};
      }
    }
  }
  if (const toml::table* t = rd.table("object.momentum_source")) {
    const std::string tn = "object.momentum_source";
    c.source_mass_kg = rd.non_negative(*t, tn, "mass_kg");
    const auto o = rd.numbers(*t, tn, "offset_m", 2);
    if (!rd.failed()) c.source_offset_m = {o[0], o[1]};
    c.source_angular_momentum_Nms = rd.number(*t, tn, "angular_momentum_Nms");
  }

  if (const toml::table* t = rd.table("trajectory")) {
    const std::string tn = "trajectory";
    auto pair = [&](const char* key, std::array<double, 2>& dst) {
      const auto v = rd.numbers(*t, tn, key, 2);
      if (!rd.failed()) dst = {v[0], v[1]};
    };
    pair("object_start_m", c.object_start_m);
    pair("object_travel_m", c.object_travel_m);
    c.object_rate_per_s = rd.non_negative(*t, tn, "object_rate_per_s");
    pair("base_start_m", c.base_start_m);
    pair("base_travel_m", c.base_travel_m);
    c.base_rate_per_s = rd.non_negative(*t, tn, "base_rate_per_s");
    c.base_angle_rad = rd.number(*t, tn, "base_angle_rad");
  }

  if (const toml::table* t = rd.table("controller")) {
    const std::string tn = "controller";
    c.rate_Hz = rd.positive(*t, tn, "rate_Hz");
    c.desired_mass_kg = rd.positive(*t, tn, "desired_mass_kg");
    c.stiffness_N_per_m = rd.non_negative(*t, tn, "stiffness_N_per_m");
    c.damping_Ns_per_m = rd.non_negative(*t, tn, "damping_Ns_per_m");
    const std::string est = rd.string(*t, tn, "contact_estimator");
    if (est == "fd_velocity") {
      c.contact_estimator = ContactEstimator::kFdVelocity;
    } else if (est == "fd_position") {
      c.contact_estimator = ContactEstimator::kFdPosition;
    } else if (est == "desired") {
      c.contact_estimator = ContactEstimator::kDesired;
    } else if (est == "commanded") {
      c.contact_estimator = ContactEstimator::kCommanded;
    } else if (!rd.failed()) {
      rd.fail(t->get("contact_estimator"), tn, "contact_estimator",
              "expected \"fd_velocity\", \"fd_position\", \"desired\" or \"commanded\", got \"" + est + "\"");
    }
    c.contact_filter_cutoff_Hz = rd.non_negative(*t, tn, "contact_filter_cutoff_Hz");
    const long order = rd.integer(*t, tn, "contact_filter_order");
    if (!rd.failed() && order != 1 && order != 2)
      rd.fail(t->get("contact_filter_order"), tn, "contact_filter_order", "must be 1 or 2");
    c.contact_filter_order = static_cast<int>(order);
    c.contact_force_base_gain = rd.non_negative(*t, tn, "contact_force_base_gain");
    if (!rd.failed() && c.contact_force_base_gain > 1.0)
      rd.fail(t->get("contact_force_base_gain"), tn, "contact_force_base_gain", "must be in [0, 1]");
    c.authority_governor = rd.boolean(*t, tn, "authority_governor");
    c.governor_torque_share = rd.positive(*t, tn, "governor_torque_share");
    if (!rd.failed() && c.governor_torque_share > 1.0)
      rd.fail(t->get("governor_torque_share"), tn, "governor_torque_share", "must be in (0, 1]");
    const auto w = rd.numbers(*t, tn, "grasp_weights", n_manip);
    if (!rd.failed()) {
      for (std::size_t i = 0; i < w.size(); ++i) {
        if (!(w[i] > 0.0)) rd.fail(t->get("grasp_weights"), tn, "grasp_weights", "must be > 0");
        c.grasp_weights[i] = w[i];
      }
    }
    const long hold = rd.integer(*t, tn, "hold_after_missed_cycles");
    const long safe = rd.integer(*t, tn, "safe_after_missed_cycles");
    if (!rd.failed() && hold < 1)
      rd.fail(t->get("hold_after_missed_cycles"), tn, "hold_after_missed_cycles", "must be >= 1");
    if (!rd.failed() && (safe < hold || safe > 1000000))
      rd.fail(t->get("safe_after_missed_cycles"), tn, "safe_after_missed_cycles",
              "must be >= hold_after_missed_cycles");
    c.hold_after_missed_cycles = static_cast<int>(hold);
    c.safe_after_missed_cycles = static_cast<int>(safe);
    c.safe_joint_damping_Nms_per_rad = rd.non_negative(*t, tn, "safe_joint_damping_Nms_per_rad");
  }

  if (rd.failed()) {
    r.error = rd.error();
    return r;
  }
  r.ok = true;
  return r;
}

}  // namespace mic
