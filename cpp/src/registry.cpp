// smic: the model registry — the built-in models (linked in, listed by the generated
// registry_table.inc) and runtime models loaded from shared libraries (smic.compile_model).
// Both hand the core the same smic_model_entry (codegen/smic_codegen/abi/smic_model_abi.h).
#include <dlfcn.h>

#include <algorithm>
#include <deque>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "smic/model.hpp"

namespace smic {
namespace {
#include "registry_table.inc"  // kModelEntries, kModelCount (build tree only)

int input_size(const FunctionEntry& f, int i) { return f.in_sizes[i]; }

Model build_model(const ModelEntry& e, const std::string& library) {
  if (e.abi_version != SMIC_MODEL_ABI_VERSION)
    throw std::runtime_error("model " + std::string(e.name ? e.name : "?") + ": generated for model ABI " +
                             std::to_string(e.abi_version) + ", this core speaks ABI " +
                             std::to_string(SMIC_MODEL_ABI_VERSION) + " (regenerate it)");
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
  m.f_rhs[0] = m.find("cl_rhs");
  m.f_rhs[1] = m.find("cl_rhs_rigid");
  m.f_rhs_aux[0] = m.find("cl_rhs_aux");
  m.f_rhs_aux[1] = m.find("cl_rhs_rigid_aux");
  m.f_rhs[2] = m.find("cl_rhs_nominal");
  m.f_rhs_aux[2] = m.find("cl_rhs_nominal_aux");
  m.f_init = m.find("cl_init");
  m.f_qdot = m.find("qdot");
  if (m.f_rhs[0] < 0 || m.f_rhs[1] < 0 || m.f_rhs[2] < 0 || m.f_rhs_aux[0] < 0 ||
      m.f_rhs_aux[1] < 0 || m.f_rhs_aux[2] < 0 || m.f_init < 0 || m.f_qdot < 0)
    throw std::logic_error("model " + m.name + ": generated table lacks a closed-loop function");
  const FunctionEntry& rhs = m.functions[m.f_rhs_aux[0]];
  // cl_rhs inputs: x, ref, road, p, pm, pc, pe, hold (the convention of codegen)
  if (input_size(rhs, 0) != m.nx) throw std::logic_error("model " + m.name + ": nx mismatch");
  m.np = input_size(rhs, 3);
  m.npc = input_size(rhs, 5);
  m.npe = input_size(rhs, 6);
  m.naux = rhs.out_rows[1];
  m.aux_u = m.dim_ee + 1;  // aux = [ee (dim_ee), f.contact, u (nu), ...]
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
  // the manifest ends with "content_hash": "<hex>" (emit.py); enough to tell two builds apart
  const std::string key = "\"content_hash\": \"";
  const auto pos = manifest.rfind(key);
  return pos == std::string::npos ? manifest : manifest.substr(pos + key.size(), 64);
}
}  // namespace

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

const Model& load_model_library(const std::string& path) {
  // RTLD_LOCAL: two builds of one model (same symbol names) can live in one process.
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* err = dlerror();
    throw std::runtime_error("cannot load model library " + path + ": " + (err ? err : "?"));
  }
  using EntryFn = const ModelEntry* (*)();
  auto fn = reinterpret_cast<EntryFn>(dlsym(handle, SMIC_MODEL_ENTRY_SYMBOL));
  if (!fn)
    throw std::runtime_error("model library " + path + " does not export " +
                             SMIC_MODEL_ENTRY_SYMBOL + " (not a smic model, or another ABI)");
  const ModelEntry* e = fn();
  if (!e || !e->name) throw std::runtime_error("model library " + path + ": empty model entry");
  Model model = build_model(*e, path);
  if (find_builtin(model.name))
    throw std::invalid_argument("model library " + path + ": '" + model.name +
                                "' is the name of a built-in model; choose another name");
  std::lock_guard<std::mutex> lock(g_mutex);
  if (const Model* old = find_runtime(model.name))
    if (content_hash(old->manifest) == content_hash(model.manifest)) return *old;
  runtime().push_back(std::move(model));
  return runtime().back();
}

}  // namespace smic
