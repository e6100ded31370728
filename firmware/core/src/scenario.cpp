// Start-up scenario loader (see mic/scenario.hpp). Built with
// TOML_EXCEPTIONS=0: every failure is a returned message, never a throw.
#include "mic/scenario.hpp"

#include <toml++/toml.h>

#include "mic_scenario_schema.hpp"  // generated from scenarios/schema/keys.toml

#include <cctype>
#include <cmath>
#include <filesystem>
#include <optional>
#include <sstream>
#include <utility>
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
                 std::string& err, const std::string_view* text = nullptr) {
  std::error_code ec;
  const std::string canon = fs::weakly_canonical(path, ec).string();
  for (const std::string& c : chain) {
    if (fs::weakly_canonical(c, ec).string() == canon) {
      std::string cyc;
      for (const std::string& x : chain) cyc += x + " -> ";
      err = path.string() + ": key 'extends': cycle " + cyc + path.string();
      return false;
    }
  }
  if (depth > 64) {
    err = path.string() + ": key 'extends': chain longer than 64 files";
    return false;
  }
  chain.push_back(path.string());
  toml::parse_result res = text != nullptr ? toml::parse(*text, path.string()) : toml::parse_file(path.string());
  if (!res) {
    std::ostringstream os;
    os << path.string() << ":" << res.error().source().begin.line << ": TOML parse error: "
       << res.error().description();
    err = os.str();
    return false;
  }
  toml::table tbl = std::move(res).table();
  if (tbl.get("robot") != nullptr) {  // mic_sffr/scenario/urdf.py reads URDFs; this loader reads none
    err = path.string() + ": key 'robot': the robot is a URDF, which this loader does not read: give it the "
          "scenario resolved by mic_sffr (python -m mic_sffr.plant resolve --scenario FILE -o OUT.toml; make run "
          "does this itself)";
    return false;
  }
  if (const toml::node* ext = tbl.get("extends")) {
    const auto s = ext->value<std::string>();
    if (!s) {
      err = path.string() + ": key 'extends': expected a string (file name of the base scenario)";
      return false;
    }
    std::string base_name = *s;  // as mic_sffr/scenario/scenario.py: ".toml" may be omitted
    if (base_name.size() < 5 || base_name.compare(base_name.size() - 5, 5, ".toml") != 0) base_name += ".toml";
    const fs::path base_path = fs::path(base_name).is_absolute() ? fs::path(base_name) : path.parent_path() / base_name;
    std::error_code fs_ec;  // the non-throwing overload: a name too long for the OS is an error, not a throw
    if (!fs::exists(base_path, fs_ec)) {
      err = path.string() + ": key 'extends': " + (fs_ec ? "cannot use " + base_path.string() + ": " + fs_ec.message()
                                                         : "no such file " + base_path.string());
      return false;
    }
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

// ---- the complete schema (generated from scenarios/schema/keys.toml) ----------------------
// Every key of the merged file is checked against it before any value is read: unknown
// keys (with "wrong unit" when only the unit suffix differs), missing keys, types, array
// lengths, value rules and choices, with the rules of the Python validator.
namespace sch = mic::scenario_schema;

constexpr bool same(const char* a, const char* b) {
  while (*a != '\0' && *a == *b) ++a, ++b;
  return *a == *b;
}
/// The schema's max of table.key, -1 when it has none (compile time).
constexpr double schema_max(const char* table, const char* key) {
  for (const sch::Key& k : sch::kKeys)
    if (same(k.table, table) && same(k.key, key)) return k.has_max ? k.max : -1.0;
  return -1.0;
}
static_assert(schema_max("supervisor", "max_holds") == static_cast<double>(kMaxSupervisorHolds),
              "scenarios/schema/keys.toml supervisor.max_holds max != kMaxSupervisorHolds (the hold ring)");

std::optional<std::pair<std::string, std::string>> unit_stem(const std::string& key) {
  for (const char* u : sch::kUnits) {
    const std::string tail = std::string("_") + u;
    if (key.size() > tail.size() && key.compare(key.size() - tail.size(), tail.size(), tail) == 0)
      return std::make_pair(key.substr(0, key.size() - tail.size()), std::string(u));
  }
  return std::nullopt;
}

bool alnum_run(const std::string& s, std::size_t b, std::size_t e) {  // [A-Za-z0-9]{1,6}
  if (e <= b || e - b > 6) return false;
  for (std::size_t i = b; i < e; ++i)
    if (!std::isalnum(static_cast<unsigned char>(s[i]))) return false;
  return true;
}

bool unit_tail_ok(const std::string& t) {  // ^[A-Za-z0-9]{1,6}(_per_[A-Za-z0-9]{1,6})?$
  const std::size_t p = t.find("_per_");
  if (p == std::string::npos) return alnum_run(t, 0, t.size());
  return alnum_run(t, 0, p) && alnum_run(t, p + 5, t.size());
}

std::string parent_of(const std::string& path) {
  const std::size_t d = path.rfind('.');
  return d == std::string::npos ? std::string() : path.substr(0, d);
}
std::string last_of(const std::string& path) {
  const std::size_t d = path.rfind('.');
  return d == std::string::npos ? path : path.substr(d + 1);
}

class SchemaChecker {
 public:
  SchemaChecker(std::string top, long n_joints, long n_manip)
      : top_(std::move(top)), n_joints_(n_joints), n_manip_(n_manip) {}
  const std::string& error() const { return err_; }

  bool table(const toml::table& t, const std::string& spath, const std::string& dotted, long links) {
    for (auto&& [k, node] : t) {
      const std::string key(k.str());
      if (!is_key(spath, key) && !is_table(spath, key)) return unknown(node, spath, join(dotted, key), key);
    }
    for (const sch::Key& k : sch::kKeys) {
      if (spath != k.table || (spath.empty() && std::string(k.key) == "extends")) continue;
      const toml::node* n = t.get(k.key);
      if (n == nullptr) return fail(nullptr, join(dotted, k.key), "missing key (not set in the file or any file it extends)");
      if (!leaf(*n, k, join(dotted, k.key), links)) return false;
    }
    for (const sch::Table& st : sch::kTables) {
      if (parent_of(st.path) != spath) continue;
      const std::string name = last_of(st.path);
      const std::string d = join(dotted, name);
      const toml::node* n = t.get(name);
      if (n == nullptr) return fail(nullptr, d, "missing key (not set in the file or any file it extends)");
      if (st.array) {
        const toml::array* a = n->as_array();
        if (a == nullptr || !a->is_array_of_tables()) return fail(n, d, "must be an array of tables ([[...]])");
        if (a->empty()) return fail(n, d, "must have at least one entry");
        for (std::size_t i = 0; i < a->size(); ++i) {
          const toml::table& e = *(*a)[i].as_table();
          long nl = -1;
          if (const toml::array* lr = e.get_as<toml::array>("link_r_m")) nl = static_cast<long>(lr->size());
          if (!table(e, st.path, d + "[" + std::to_string(i) + "]", nl)) return false;
        }
      } else {
        const toml::table* sub = n->as_table();
        if (sub == nullptr) return fail(n, d, std::string("must be a table, got ") + type_of(*n));
        if (!table(*sub, st.path, d, links)) return false;
      }
    }
    return true;
  }

 private:
  static std::string join(const std::string& a, const std::string& b) { return a.empty() ? b : a + "." + b; }
  static bool is_key(const std::string& spath, const std::string& key) {
    for (const sch::Key& k : sch::kKeys)
      if (spath == k.table && key == k.key) return true;
    return false;
  }
  static bool is_table(const std::string& spath, const std::string& key) {
    for (const sch::Table& t : sch::kTables)
      if (parent_of(t.path) == spath && last_of(t.path) == key) return true;
    return false;
  }
  static const char* type_of(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::string: return "str";
      case toml::node_type::integer: return "int";
      case toml::node_type::floating_point: return "float";
      case toml::node_type::boolean: return "bool";
      case toml::node_type::array: return "array";
      case toml::node_type::table: return "table";
      default: return "date/time";
    }
  }
  static const char* kind_name(char k) {
    return k == 'f' ? "float" : k == 'i' ? "int" : k == 's' ? "str" : "bool";
  }

  bool fail(const toml::node* n, const std::string& dotted, const std::string& what) {
    if (!err_.empty()) return false;
    std::string file = top_, line;
    if (n != nullptr && n->source().path) {
      file = *n->source().path;
      line = ":" + std::to_string(n->source().begin.line);
    }
    err_ = file + line + ": key '" + dotted + "': " + what;
    return false;
  }

  bool unknown(const toml::node& n, const std::string& spath, const std::string& dotted, const std::string& key) {
    const auto su = unit_stem(key);
    std::string names;
    for (const sch::Key& k : sch::kKeys) {
      if (spath != k.table || (spath.empty() && std::string(k.key) == "extends")) continue;
      names += std::string(names.empty() ? "" : ", ") + k.key;
      const auto es = unit_stem(k.key);
      if (!es) continue;
      const std::string& stem = es->first;
      if (key.size() > stem.size() + 1 && key.compare(0, stem.size() + 1, stem + "_") == 0 &&
          unit_tail_ok(key.substr(stem.size() + 1)) && (!su || su->first == stem))
        return fail(&n, dotted, "wrong unit: expected " + std::string(k.key) + " (unit " + es->second + "), got " + key);
    }
    for (const sch::Table& t : sch::kTables)
      if (parent_of(t.path) == spath) names += std::string(names.empty() ? "" : ", ") + last_of(t.path);
    return fail(&n, dotted, "unknown key (known here: " + names + ")");
  }

  bool scalar(const toml::node& n, const sch::Key& k, const std::string& dotted) {
    const char kind = k.kind;
    const bool ok = kind == 'f' ? (n.is_floating_point() || n.is_integer())
                  : kind == 'i' ? n.is_integer()
                  : kind == 's' ? n.is_string() : n.is_boolean();
    if (!ok) return fail(&n, dotted, std::string("wrong type: must be ") + kind_name(kind) + ", got " + type_of(n));
    const std::string choices = k.choices;
    if (!choices.empty()) {
      std::string v = n.is_string() ? n.as_string()->get() : n.is_integer() ? std::to_string(n.as_integer()->get()) : "";
      bool found = false;
      std::istringstream is(choices);
      for (std::string c; std::getline(is, c, '|');) found = found || c == v;
      if (!found) {
        std::string list = choices;
        for (char& ch : list) if (ch == '|') ch = ',';
        return fail(&n, dotted, "must be one of " + list + ", got " + v);
      }
    }
    if (kind == 'f' || kind == 'i') {
      const double v = n.is_integer() ? static_cast<double>(n.as_integer()->get()) : n.as_floating_point()->get();
      const std::string r = k.rule;
      std::ostringstream os;
      os << v;
      if (!std::isfinite(v)) return fail(&n, dotted, "must be finite, got " + os.str());
      if (r == ">0" && !(v > 0)) return fail(&n, dotted, "must be > 0, got " + os.str());
      if (r == ">=0" && !(v >= 0)) return fail(&n, dotted, "must be >= 0, got " + os.str());
      if (r == ">=1" && !(v >= 1)) return fail(&n, dotted, "must be >= 1, got " + os.str());
      if (k.has_max && !(v <= k.max)) {
        std::ostringstream mx;
        if (k.max == std::floor(k.max)) mx << static_cast<long long>(k.max); else mx << k.max;
        return fail(&n, dotted, "must be <= " + mx.str() + ", got " + os.str());
      }
    }
    return true;
  }

  bool leaf(const toml::node& n, const sch::Key& k, const std::string& dotted, long links) {
    if (k.length == -1) return scalar(n, k, dotted);
    const long want = k.length >= 0 ? k.length : k.length == -2 ? links : k.length == -3 ? n_joints_ : n_manip_;
    const toml::array* a = n.as_array();
    if (a == nullptr) return fail(&n, dotted, std::string("must be an array of ") + kind_name(k.kind) + ", got " + type_of(n));
    if (want >= 0 && static_cast<long>(a->size()) != want) {
      const char* what = k.length == -2 ? " = the number of links (length of link_r_m)"
                         : k.length == -3 ? " = the number of joints of all appendages"
                         : k.length == -4 ? " = the number of end-effectors" : "";
      return fail(&n, dotted, "must have " + std::to_string(want) + " elements" + what + ", got " + std::to_string(a->size()));
    }
    if (k.length == -2 && a->empty()) return fail(&n, dotted, "must have at least one element");
    for (std::size_t i = 0; i < a->size(); ++i)
      if (!scalar((*a)[i], k, dotted + "[" + std::to_string(i) + "]")) return false;
    return true;
  }

  std::string top_;
  long n_joints_;
  long n_manip_;
  std::string err_;
};

std::string check_schema(const toml::table& root, const std::string& top) {
  long n_joints = -1, n_manip = -1;
  if (const toml::array* apps = root.get_as<toml::array>("appendage")) {
    n_joints = 0;
    n_manip = 0;
    for (const toml::node& e : *apps) {
      const toml::table* t = e.as_table();
      const toml::array* lr = t != nullptr ? t->get_as<toml::array>("link_r_m") : nullptr;
      const auto ee = t != nullptr ? t->get_as<std::string>("end_effector") : nullptr;
      if (lr == nullptr || ee == nullptr) { n_joints = n_manip = -1; break; }
      n_joints += static_cast<long>(lr->size());
      n_manip += ee->get() != "none" ? 1 : 0;   // the end-effectors: one grasp each
    }
  }
  SchemaChecker ck(top, n_joints, n_manip);
  if (!ck.table(root, "", "", -1)) return ck.error();
  // The cross-key rules of mic_sffr/scenario/scenario.py _cross_checks (the schema holds for the file now).
  const toml::array& apps = *root.get_as<toml::array>("appendage");
  const auto name_of = [&](std::size_t i) { return apps[i].as_table()->get_as<std::string>("name")->get(); };
  const auto at = [&](const toml::node* n, const std::string& key, const std::string& what) {
    std::string f = top, line;
    if (n != nullptr && n->source().path) {
      f = *n->source().path;
      line = ":" + std::to_string(n->source().begin.line);
    }
    return f + line + ": key '" + key + "': " + what;
  };
  for (std::size_t i = 0; i < apps.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (name_of(i) == name_of(j))
        return at(apps[i].as_table()->get("name"), "appendage[" + std::to_string(i) + "].name",
                  "duplicate appendage name '" + name_of(i) + "'");
  for (const char* ee : {"pivot", "rcc"}) {
    std::size_t count = 0, idx = 0;
    for (std::size_t i = 0; i < apps.size(); ++i)
      if (apps[i].as_table()->get_as<std::string>("end_effector")->get() == ee) ++count, idx = i;
    const bool pivot = std::string(ee) == "pivot";  // the pivot fixes the object; the plant has one RCC
    if (pivot ? count != 1 : count > 1)
      return at(root.get("appendage"), "appendage", std::string(pivot ? "exactly" : "at most") +
                " one appendage must have end_effector = '" + ee + "', found " + std::to_string(count));
    if (count == 0) continue;
    if (apps[idx].as_table()->get_as<std::string>("role")->get() != "manipulator")
      return at(apps[idx].as_table()->get("role"), "appendage[" + std::to_string(idx) + "].role",
                std::string("the ") + ee + " end-effector needs role 'manipulator'");
  }
  for (std::size_t i = 0; i < apps.size(); ++i) {
    const toml::table& t = *apps[i].as_table();
    if (t.get_as<std::string>("role")->get() != "wheel") continue;
    const toml::array& lr = *t.get_as<toml::array>("link_r_m");
    if (lr.size() != 1 || lr[0].value_or(1.0) != 0.0)
      return at(t.get("link_r_m"), "appendage[" + std::to_string(i) + "].link_r_m",
                "a wheel has one joint and its CM on its axis: must be [0.0]");
  }
  const toml::table& arm = *root.at_path("disturbance.arm").as_table();
  const std::string dn = arm.get_as<std::string>("appendage")->get();
  long joints_of = -1;
  for (std::size_t i = 0; i < apps.size(); ++i)
    if (name_of(i) == dn) joints_of = static_cast<long>(apps[i].as_table()->get_as<toml::array>("link_r_m")->size());
  if (joints_of < 0) return at(arm.get("appendage"), "disturbance.arm.appendage", "no appendage named '" + dn + "'");
  if (arm.get_as<std::int64_t>("joint")->get() > joints_of)
    return at(arm.get("joint"), "disturbance.arm.joint",
              "appendage " + dn + " has " + std::to_string(joints_of) + " joints");
  const toml::table& ctl = *root.get_as<toml::table>("controller");
  if (ctl.get_as<std::int64_t>("safe_after_missed_cycles")->get() < ctl.get_as<std::int64_t>("hold_after_missed_cycles")->get())
    return at(ctl.get("safe_after_missed_cycles"), "controller.safe_after_missed_cycles",
              "must be >= hold_after_missed_cycles");
  return {};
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

ScenarioResult load_scenario_impl(const std::string& path, const std::string_view* text);

}  // namespace

ScenarioResult load_scenario(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    ScenarioResult r;
    r.error = path + (ec ? ": cannot use the scenario path: " + ec.message() : ": scenario file not found");
    return r;
  }
  return load_scenario_impl(path, nullptr);
}

ScenarioResult load_scenario_text(std::string_view text, const std::string& path) {
  return load_scenario_impl(path, &text);
}

namespace {
ScenarioResult load_scenario_impl(const std::string& path, const std::string_view* text) {
  ScenarioResult r;
  toml::table root;
  std::vector<std::string> chain;
  std::string err;
  if (!load_merged(fs::path(path), 0, root, chain, err, text)) {
    r.error = err;
    return r;
  }
  std::string top = path;
  if (chain.size() > 1) {
    top += " (merged with";
    for (std::size_t i = 1; i < chain.size(); ++i) top += " " + chain[i];
    top += ")";
  }
  if (std::string e = check_schema(root, top); !e.empty()) {
    r.error = e;
    return r;
  }
  Reader rd(root, top);
  ControllerConfig& c = r.config;

  if (const toml::table* t = rd.table("scenario")) {
    r.name = rd.string(*t, "scenario", "name");
    if (t->get("duration_s") != nullptr) r.duration_s = rd.positive(*t, "scenario", "duration_s");
  }

  if (const toml::table* t = rd.table("obstacle")) {
    r.obstacle.x_m = rd.number(*t, "obstacle", "x_m");
    r.obstacle.stiffness_N_per_m = rd.positive(*t, "obstacle", "stiffness_N_per_m");
    r.obstacle.at_cm = rd.string(*t, "obstacle", "contact_point") == "cm";  // the schema checked the choices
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
        } else if (role == "wheel") {
          a.role = Role::kWheel;
        } else {
          rd.fail(t->get("role"), tn, "role",
                  "expected \"manipulator\", \"antenna\" or \"wheel\", got \"" + role + "\"");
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
      if (n_manip != 1 && n_manip != 2) {
        rd.fail(t->get("grasp_offset_m"), "object", "grasp_offset_m",
                "the grasp layout (grasp 1 at -r_e1, grasp 2 at +r_e2 on the object's x axis) is defined for "
                "one or two manipulators; this scenario has " + std::to_string(n_manip));
      } else {  // the schema checked one entry per manipulator, each >= 0
        c.grasp_point_m[0] = {-g[0], 0.0};
        if (n_manip == 2) c.grasp_point_m[1] = {g[1], 0.0};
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
    c.object_rate_per_s = rd.positive(*t, tn, "object_rate_per_s");
    pair("base_start_m", c.base_start_m);
    pair("base_travel_m", c.base_travel_m);
    c.base_rate_per_s = rd.positive(*t, tn, "base_rate_per_s");
    c.base_angle_rad = rd.number(*t, tn, "base_angle_rad");
    c.antenna_angle_offset_rad = rd.number(*t, tn, "antenna_angle_offset_rad");
  }

  if (const toml::table* t = rd.table("controller")) {
    const std::string tn = "controller";
    const std::string law = rd.string(*t, tn, "law");
    bool known_law = false;
    std::string law_names;
    for (const Law l : kLaws) {
      law_names += std::string(law_names.empty() ? "" : ", ") + "\"" + to_string(l) + "\"";
      if (law == to_string(l)) {
        c.law = l;
        known_law = true;
      }
    }
    if (!known_law && !rd.failed())
      rd.fail(t->get("law"), tn, "law", "expected one of " + law_names + ", got \"" + law + "\"");
    c.rate_Hz = rd.positive(*t, tn, "rate_Hz");
    c.desired_mass_kg = rd.positive(*t, tn, "desired_mass_kg");
    c.stiffness_N_per_m = rd.positive(*t, tn, "stiffness_N_per_m");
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
    c.contact_force_base_gain = rd.non_negative(*t, tn, "contact_force_base_gain");  // <= 1: the schema's max
    c.authority_governor = rd.boolean(*t, tn, "authority_governor");
    c.governor_torque_share = rd.positive(*t, tn, "governor_torque_share");  // <= 1: the schema's max
    c.internal_force_N = rd.number(*t, tn, "internal_force_N");
    const auto w = rd.numbers(*t, tn, "grasp_weights", n_manip);
    if (!rd.failed()) {
      for (std::size_t i = 0; i < w.size(); ++i) {
        if (!(w[i] > 0.0)) rd.fail(t->get("grasp_weights"), tn, "grasp_weights", "must be > 0");
        c.grasp_weights[i] = w[i];
      }
    }
    // ranges and safe >= hold: check_schema (the schema's rule and max, the cross-key rule)
    const long hold = rd.integer(*t, tn, "hold_after_missed_cycles");
    const long safe = rd.integer(*t, tn, "safe_after_missed_cycles");
    c.hold_after_missed_cycles = static_cast<int>(hold);
    c.safe_after_missed_cycles = static_cast<int>(safe);
    c.safe_joint_damping_Nms_per_rad = rd.non_negative(*t, tn, "safe_joint_damping_Nms_per_rad");
  }

  if (const toml::table* t = rd.table("supervisor")) {
    const std::string tn = "supervisor";
    c.supervisor_enabled = rd.boolean(*t, tn, "enabled");
    c.supervisor_object_error_max_m = rd.non_negative(*t, tn, "object_error_max_m");
    c.supervisor_task_position_error_max_m = rd.non_negative(*t, tn, "task_position_error_max_m");
    c.supervisor_task_angle_error_max_rad = rd.non_negative(*t, tn, "task_angle_error_max_rad");
    c.supervisor_base_rate_max_rad_per_s = rd.non_negative(*t, tn, "base_rate_max_rad_per_s");
    const long cycles = rd.integer(*t, tn, "violation_cycles");  // [1, 1e8]: the schema's rule and max
    c.supervisor_violation_cycles = static_cast<int>(cycles);
    c.supervisor_hold_window_s = rd.non_negative(*t, tn, "hold_window_s");
    const long holds = rd.integer(*t, tn, "max_holds");  // [0, 256]: the schema's rule and max
    c.supervisor_max_holds = static_cast<int>(holds);
  }

  if (rd.failed()) {
    r.error = rd.error();
    return r;
  }
  r.ok = true;
  return r;
}

}  // namespace

}  // namespace mic
