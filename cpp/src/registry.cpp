// smic: the model registry — the built-in models (linked in, listed by the generated
// registry_table.inc) and runtime models loaded from shared libraries (smic.compile_model).
// Both hand the core the same smic_model_entry (codegen/smic_codegen/abi/smic_model_abi.h).
#include <dlfcn.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "smic/lanes.hpp"
#include "smic/model.hpp"

namespace smic {
namespace {
#include "registry_table.inc"  // kModelEntries, kModelCount (build tree only)

[[noreturn]] void bad_entry(const std::string& model, const std::string& what) {
  throw std::runtime_error("model " + model + ": " + what +
                           " (a library built by another smic? rebuild it with "
                           "smic.compile_model(..., force=True))");
}

std::string sizes(const int* v, int n) {
  std::string s = "[";
  for (int i = 0; i < n; ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
}

// The function `fname` must exist with these dense input sizes and outputs (rows, 1).
int expect_function(const Model& m, const char* fname, const std::vector<int>& in,
                    const std::vector<int>& out_rows) {
  const int fi = m.find(fname);
  if (fi < 0) bad_entry(m.name, std::string("the function table lacks ") + fname);
  const FunctionEntry& f = m.functions[fi];
  if (!f.eval || !f.work || f.n_in < 0 || f.n_out < 0 ||
      (f.n_in > 0 && !f.in_sizes) || (f.n_out > 0 && (!f.out_rows || !f.out_cols)))
    bad_entry(m.name, std::string(fname) + ": null entry in the function table");
  const std::string got = "n_in " + std::to_string(f.n_in) + " " + sizes(f.in_sizes, f.n_in) +
                          ", n_out " + std::to_string(f.n_out) + " rows " +
                          sizes(f.out_rows, f.n_out) + " cols " + sizes(f.out_cols, f.n_out);
  const std::string want = "n_in " + std::to_string(in.size()) + " " +
                           sizes(in.data(), static_cast<int>(in.size())) + ", n_out " +
                           std::to_string(out_rows.size()) + " rows " +
                           sizes(out_rows.data(), static_cast<int>(out_rows.size())) + " cols 1";
  bool ok = f.n_in == static_cast<int>(in.size()) && f.n_out == static_cast<int>(out_rows.size());
  for (int i = 0; ok && i < f.n_in; ++i) ok = f.in_sizes[i] == in[i];
  for (int i = 0; ok && i < f.n_out; ++i) ok = f.out_rows[i] == out_rows[i] && f.out_cols[i] == 1;
  if (!ok) bad_entry(m.name, std::string(fname) + " has " + got + "; the core expects " + want);
  return fi;
}

void expect_offset(const Model& m, const char* field, int value, int lo, int hi) {
  if (value != -1 && (value < lo || value >= hi))
    bad_entry(m.name, std::string("entry offset ") + field + " = " + std::to_string(value) +
                          " outside [" + std::to_string(lo) + ", " + std::to_string(hi) +
                          ") (or -1: absent)");
}

// The instruction-set tiers of smic_codegen/sources.py ISA_TIERS, lowest first: a twin of a
// stage function is listed as "<function>@<tier>" and performs its operations (no contraction).
constexpr const char* kIsaTiers[] = {"baseline", "x86-64-v3", "x86-64-v4"};
constexpr int kNumTiers = 3;

int tier_index(const std::string& tier) {
  for (int i = 0; i < kNumTiers; ++i)
    if (tier == kIsaTiers[i]) return i;
  return -1;
}

// the CPU's highest tier (the OS saving the registers included: __builtin_cpu_supports)
int cpu_tier() {
#if defined(__x86_64__) && defined(__GNUC__)
#if (!defined(__clang__) && __GNUC__ >= 12) || (defined(__clang__) && __clang_major__ >= 18)
  if (__builtin_cpu_supports("x86-64-v4")) return 2;
  if (__builtin_cpu_supports("x86-64-v3")) return 1;
#else
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx2") &&
      __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2"))
    return 2;
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
      __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2"))
    return 1;
#endif
#endif
  return 0;
}

// Point the stage functions at the best tier the process may call: each "<f>@<tier>" entry
// replaces f's eval and work in a copy of the table.  An entry that is f itself means the
// library's stage units were compiled for that tier alone (a user model): refused if the CPU
// or SMIC_ISA does not allow the tier, as its code could not run.
void select_tier(Model& m) {
  const int allowed = tier_index(isa_tier());
  std::vector<std::pair<int, int>> best;  // (function, its entry of the chosen tier)
  int chosen = 0;
  for (int i = 0; i < m.n_functions; ++i) {
    const std::string fname = m.functions[i].name;
    const std::size_t at = fname.find('@');
    if (at == std::string::npos) continue;
    const int tier = tier_index(fname.substr(at + 1));
    const int base = m.find(fname.substr(0, at));
    if (tier <= 0 || base < 0)
      bad_entry(m.name, "function table entry " + fname + " names no function and tier "
                        "(x86-64-v3, x86-64-v4) of this core");
    const FunctionEntry &f = m.functions[i], &b = m.functions[base];
    bool same = f.n_in == b.n_in && f.n_out == b.n_out && f.eval && f.work &&
                (f.n_in == 0 || f.in_sizes) && (f.n_out == 0 || (f.out_rows && f.out_cols));
    for (int k = 0; same && k < f.n_in; ++k) same = f.in_sizes[k] == b.in_sizes[k];
    for (int k = 0; same && k < f.n_out; ++k)
      same = f.out_rows[k] == b.out_rows[k] && f.out_cols[k] == b.out_cols[k];
    if (!same) bad_entry(m.name, fname + ": not the inputs and outputs of " + b.name);
    if (f.eval == b.eval && tier > allowed)
      throw std::runtime_error(
          "model " + m.name + ": its library was compiled for " + kIsaTiers[tier] +
          " and this process may call only " + kIsaTiers[allowed] +
          " (the CPU, or the environment variable SMIC_ISA): compile it here, "
          "smic.compile_model(..., force=True)");
    if (tier > allowed || tier < chosen) continue;
    if (tier > chosen) best.clear();
    chosen = tier;
    best.emplace_back(base, i);
  }
  m.isa = kIsaTiers[chosen];
  if (best.empty()) return;
  auto table = std::make_shared<std::vector<FunctionEntry>>(m.functions,
                                                            m.functions + m.n_functions);
  for (const auto& [base, twin] : best) {
    (*table)[base].eval = m.functions[twin].eval;
    (*table)[base].work = m.functions[twin].work;
  }
  m.functions = table->data();
  m.tier_table = std::move(table);
}

Model build_model(const ModelEntry& e, const std::string& library) {
  const std::string name = e.name ? e.name : "?";
  if (e.abi_version != SMIC_MODEL_ABI_VERSION)
    bad_entry(name, "generated for model ABI v" + std::to_string(e.abi_version) +
                        "; this smic reads ABI v" + std::to_string(SMIC_MODEL_ABI_VERSION));
  if (e.struct_size != static_cast<int>(sizeof(ModelEntry)) ||
      e.function_entry_size != static_cast<int>(sizeof(FunctionEntry)))
    bad_entry(name, "entry struct sizes " + std::to_string(e.struct_size) + " / " +
                        std::to_string(e.function_entry_size) + " bytes, this core's are " +
                        std::to_string(sizeof(ModelEntry)) + " / " +
                        std::to_string(sizeof(FunctionEntry)) + " (smic_model_entry / "
                        "smic_function_entry)");
  if (!e.name || !e.manifest || !e.functions || e.n_functions <= 0)
    bad_entry(name, "empty name, manifest or function table");
  if (e.nq < 1 || e.nv < 1 || e.ny < 0 || e.ny >= e.nv || e.m < 1 || e.dim_ee < 0)
    bad_entry(name, "dims nq " + std::to_string(e.nq) + ", nv " + std::to_string(e.nv) +
                        ", ny " + std::to_string(e.ny) + ", m " + std::to_string(e.m) +
                        ": need nq, nv, m >= 1 and 0 <= ny < nv");
  Model m;
  m.name = e.name;
  m.library = library;
  m.manifest = e.manifest;
  m.functions = e.functions;
  m.n_functions = e.n_functions;
  m.nq = e.nq;
  m.ny = e.ny;
  m.nslow = e.nv - e.ny;  // actuated (slow) velocity coordinates
  m.m = e.m;
  m.dim_ee = e.dim_ee;
  m.nv = e.nv;
  m.velocity_is_qdot = e.velocity_is_qdot != 0;
  m.nx = e.nq + e.nv + 2 * e.m;
  for (int i = 0; i < m.n_functions; ++i)
    if (!m.functions[i].name) bad_entry(name, "function " + std::to_string(i) + " has no name");
  // the parameter sizes are what cl_init takes (always built; every closed-loop function must
  // agree: x, ref, road, p, pm, pc, pe, hold), the aux channels what the *_aux twins return
  {
    const int fi = m.find("cl_init");
    if (fi < 0) bad_entry(name, "the function table lacks cl_init");
    const FunctionEntry& f = m.functions[fi];
    if (f.n_in != 8 || !f.in_sizes)
      bad_entry(name, "cl_init has n_in " + std::to_string(f.n_in) + "; the core expects 8");
    m.np = f.in_sizes[3];
    m.npc = f.in_sizes[5];
    m.npe = f.in_sizes[6];
    m.naux = -1;
    for (const char* stage : kStageFunctions) {
      const int ai = m.find(std::string(stage) + "_aux");
      if (ai < 0) continue;
      const FunctionEntry& a = m.functions[ai];
      if (a.n_out != 2 || !a.out_rows)
        bad_entry(name, std::string(stage) + "_aux has n_out " + std::to_string(a.n_out) +
                            "; the core expects 2");
      m.naux = a.out_rows[1];
      break;
    }
    if (m.naux < 0) bad_entry(name, "the function table has no closed-loop *_aux function");
  }
  const std::vector<int> cl_in = {m.nx,    4 * m.m, 3 * m.ny, m.np,
                                  m.np,    m.npc,   m.npe,    1 + m.nslow};
  // a variant the library does not hold stays -1 (its stage function and twin come together)
  for (int v = 0; v < 3; ++v) {
    const std::string stage = kStageFunctions[v], twin = stage + "_aux";
    if ((m.find(stage) < 0) != (m.find(twin) < 0))
      bad_entry(name, "the function table has only one of " + stage + " and " + twin);
    if (m.find(stage) < 0) continue;
    m.f_rhs[v] = expect_function(m, stage.c_str(), cl_in, {m.nx});
    m.f_rhs_aux[v] = expect_function(m, twin.c_str(), cl_in, {m.nx, m.naux});
  }
  // build-time specialisations (codegen/smic_codegen/variants.py): every <stage>_holds with
  // its stage function <stage>; the parent is the longest general stage name (f_rhs) prefixing
  // it.  A library without them (or with the predicate but not the stage, e.g. compiled
  // lazily) runs the general variants, which give the same values.
  {
    const std::string suffix = "_holds";
    for (int i = 0; i < m.n_functions; ++i) {
      const std::string fname = m.functions[i].name;
      if (fname.size() <= suffix.size() ||
          fname.compare(fname.size() - suffix.size(), suffix.size(), suffix) != 0)
        continue;
      const std::string stage = fname.substr(0, fname.size() - suffix.size());
      Specialisation s;
      std::size_t longest = 0;
      for (int v = 0; v < 3; ++v) {
        const std::string prefix = std::string(kStageFunctions[v]) + "_";
        if (stage.compare(0, prefix.size(), prefix) == 0 && prefix.size() > longest) {
          s.parent = v;
          longest = prefix.size();
        }
      }
      if (s.parent < 0)
        bad_entry(name, fname + " names no specialisation of cl_rhs, cl_rhs_rigid or "
                            "cl_rhs_nominal");
      // a specialisation of a variant group the library does not hold is not held either
      if (m.find(stage) < 0 || m.f_rhs[s.parent] < 0) continue;
      s.f_stage = expect_function(m, stage.c_str(), cl_in, {m.nx});
      s.f_holds = expect_function(m, fname.c_str(), {m.npc}, {1});
      m.specialisations.push_back(s);
    }
  }
  select_tier(m);
  m.f_init = expect_function(m, "cl_init", cl_in, {m.m});
  m.f_qdot = expect_function(m, "qdot", {m.nq, m.nv, m.np}, {m.nq});
  // the zero-order hold reads u from the aux channels: it is required
  if (e.aux_u < 0 || e.aux_u + m.nslow > m.naux)
    bad_entry(name, "entry offset aux_u = " + std::to_string(e.aux_u) + ": the " +
                        std::to_string(m.nslow) + " torque channels must lie in the " +
                        std::to_string(m.naux) + " aux channels");
  expect_offset(m, "aux_contact", e.aux_contact, 0, m.naux);
  expect_offset(m, "aux_sigma_min", e.aux_sigma_min, 0, m.naux);
  expect_offset(m, "pc_k_m", e.pc_k_m, 0, m.npc);
  m.aux_u = e.aux_u;
  m.aux_contact = e.aux_contact;
  m.aux_sigma_min = e.aux_sigma_min;
  m.pc_k_m = e.pc_k_m;
  for (int i = 0; i < m.n_functions; ++i) {
    int a, r, iw, w;
    m.functions[i].work(&a, &r, &iw, &w);
    m.sz_arg = std::max(m.sz_arg, a);
    m.sz_res = std::max(m.sz_res, r);
    m.sz_iw = std::max(m.sz_iw, iw);
    m.sz_w = std::max(m.sz_w, w);
  }
  return m;
}

const std::vector<Model>& builtins() {
  static const std::vector<Model> all = [] {
    std::vector<Model> v;
    for (int i = 0; i < kModelCount; ++i) v.push_back(build_model(*kModelEntries[i](), ""));
    return v;
  }();
  return all;
}

// Runtime models.  A deque never moves its elements, so references handed out stay valid; the
// libraries are never closed, because results, Data and other threads may still run their code.
// A name may be loaded again with other content (a user iterating on a model): lookups then
// return the newest, models already handed out keep working.
std::mutex g_mutex;
std::deque<Model>& runtime() {
  static std::deque<Model> d;
  return d;
}

const Model* find_builtin(const std::string& name) {
  for (const Model& m : builtins())
    if (m.name == name) return &m;
  return nullptr;
}

const Model* find_runtime(const std::string& name) {  // caller holds g_mutex
  const auto& d = runtime();
  for (auto it = d.rbegin(); it != d.rend(); ++it)
    if (it->name == name) return &*it;
  return nullptr;
}

std::string content_hash(const std::string& manifest) {
  // the manifest holds "content_hash": "<hex>" (emit.py); enough to tell two builds apart
  const std::string key = "\"content_hash\": \"";
  const auto pos = manifest.rfind(key);
  return pos == std::string::npos ? manifest : manifest.substr(pos + key.size(), 64);
}
}  // namespace

std::string isa_tier() {
  const int cpu = cpu_tier();
  const char* env = std::getenv("SMIC_ISA");
  if (!env || !*env) return kIsaTiers[cpu];
  const int cap = tier_index(env);
  if (cap < 0)
    throw std::invalid_argument(std::string("environment variable SMIC_ISA = '") + env +
                                "': expected baseline, x86-64-v3 or x86-64-v4 (the highest "
                                "instruction-set tier of the stage functions), or unset");
  return kIsaTiers[std::min(cap, cpu)];
}

int Model::find(const std::string& fname) const {
  for (int i = 0; i < n_functions; ++i)
    if (fname == functions[i].name) return i;
  return -1;
}

std::vector<std::string> list_models() {
  std::vector<std::string> names;
  for (const Model& m : builtins()) names.push_back(m.name);
  std::lock_guard<std::mutex> lock(g_mutex);
  for (const Model& m : runtime())
    if (std::find(names.begin(), names.end(), m.name) == names.end()) names.push_back(m.name);
  return names;
}

bool is_builtin_model(const std::string& name) { return find_builtin(name) != nullptr; }

const Model& get_model(const std::string& name) {
  if (const Model* m = find_builtin(name)) return *m;
  {
    std::lock_guard<std::mutex> lock(g_mutex);
    if (const Model* m = find_runtime(name)) return *m;
  }
  std::string valid;
  for (const std::string& n : list_models()) valid += (valid.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown model '" + name + "'; registered models: " + valid);
}

namespace {
// The cache key the library says it was built for ("" if it has none).
std::string build_key_of(void* handle) {
  const auto* key = static_cast<const char*>(dlsym(handle, kBuildKeySymbol));
  return key ? std::string(key, strnlen(key, 128)) : std::string();
}
}  // namespace

const Model& load_model_library(const std::string& path, const std::string& expected_name,
                                const std::string& expected_key) {
  // RTLD_LOCAL: two builds of one model (same symbol names) can live in one process.
  void* raw = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!raw) {
    const char* err = dlerror();
    throw std::runtime_error("cannot load model library " + path + ": " + (err ? err : "?"));
  }
  // closed on every failure path; released (never closed) once the model is registered
  std::unique_ptr<void, int (*)(void*)> handle(raw, &dlclose);
  using EntryFn = const ModelEntry* (*)();
  auto fn = reinterpret_cast<EntryFn>(dlsym(raw, SMIC_MODEL_ENTRY_SYMBOL));
  if (!fn) {
    // name the ABI the library was built for, if it is a smic model of another version
    for (int v = 1; v < SMIC_MODEL_ABI_VERSION + 16; ++v) {
      const std::string sym = SMIC_MODEL_ENTRY_PREFIX + std::to_string(v);
      if (v != SMIC_MODEL_ABI_VERSION && dlsym(raw, sym.c_str()))
        throw std::runtime_error(
            "model library " + path + " was built for model ABI v" + std::to_string(v) +
            " (it exports " + sym + "); this smic reads ABI v" +
            std::to_string(SMIC_MODEL_ABI_VERSION) +
            ": rebuild it with smic.compile_model(..., force=True)");
    }
    throw std::runtime_error("model library " + path + " does not export " +
                             SMIC_MODEL_ENTRY_SYMBOL + " (not a smic model library)");
  }
  const ModelEntry* e = fn();
  if (!e) throw std::runtime_error("model library " + path + ": null model entry");
  Model model = build_model(*e, path);
  if (!expected_name.empty() && model.name != expected_name)
    throw LibraryMismatch("model library " + path + " holds model '" + model.name +
                          "', not the requested '" + expected_name + "'");
  if (!expected_key.empty()) {
    const std::string key = build_key_of(raw);
    if (key != expected_key)
      throw LibraryMismatch("model library " + path + " was built for cache key '" +
                            (key.empty() ? std::string("(none)") : key) + "', not '" +
                            expected_key + "'");
  }
  if (find_builtin(model.name))
    throw std::invalid_argument("model library " + path + ": '" + model.name +
                                "' is the name of a built-in model; choose another name");
  std::lock_guard<std::mutex> lock(g_mutex);
  // the same build loaded again: the loaded one (the content hash leaves the lane forms out,
  // so a build that adds them replaces one without)
  if (const Model* old = find_runtime(model.name))
    if (content_hash(old->manifest) == content_hash(model.manifest) &&
        lane_widths(*old) == lane_widths(model))
      return *old;
  runtime().push_back(std::move(model));
  handle.release();  // never unloaded: results, Data and other threads may still run its code
  return runtime().back();
}

}  // namespace smic
