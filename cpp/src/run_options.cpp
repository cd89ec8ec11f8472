// smic: validation and text serialisation of RunOptions (see run_options.hpp).
#include "smic/run_options.hpp"

#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <type_traits>

namespace smic {

const char* to_string(Status s) {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kNonFinite: return "non-finite state";
    case Status::kStateBound: return "state bound exceeded";
    case Status::kEvalError: return "generated function error";
    case Status::kIllConditioned: return "ill-conditioned task Jacobian";
    case Status::kInitError: return "initial compensator state error";
    case Status::kLimitExceeded: return "limit exceeded";
    case Status::kCancelled: return "cancelled";
  }
  return "unknown";
}

int field_size(const Model& model, FieldSize s) {
  switch (s) {
    case FieldSize::kNp: return model.np;
    case FieldSize::kNpc: return model.npc;
    case FieldSize::kNpe: return model.npe;
    case FieldSize::kM: return model.m;
    case FieldSize::kNy: return model.ny;
    case FieldSize::kNslow: return model.nslow;
    case FieldSize::kNqNv: return model.nq + model.nv;
    case FieldSize::kScalar:
    case FieldSize::kAny: break;
  }
  return -1;
}

namespace {
const char* size_name(FieldSize s) {
  switch (s) {
    case FieldSize::kNp: return "np";
    case FieldSize::kNpc: return "npc";
    case FieldSize::kNpe: return "npe";
    case FieldSize::kM: return "m";
    case FieldSize::kNy: return "ny";
    case FieldSize::kNslow: return "nslow";
    case FieldSize::kNqNv: return "nq + nv";
    default: return "?";
  }
}

// shortest representation that reads back as the same double (messages and to_text)
std::string fmt(double v) {
  char buf[40];
  for (int prec = 6; prec <= 17; ++prec) {
    std::snprintf(buf, sizeof buf, "%.*g", prec, v);
    if (std::strtod(buf, nullptr) == v || std::isnan(v)) break;
  }
  return buf;
}

[[noreturn]] void bad(const std::string& field, const std::string& value,
                      const std::string& allowed) {
  throw std::invalid_argument("RunOptions." + field + " = " + value + ": " + allowed);
}

template <class E>
void check_enum(const char* field, E v, int hi, const char* names) {
  const int i = static_cast<int>(v);
  if (i < 0 || i > hi) bad(field, std::to_string(i), std::string("must be one of ") + names);
}
}  // namespace

void validate(const Model& model, const RunOptions& o) {
  for_each_field([&](const char* name, auto member, FieldSize size, const char*) {
    using T = std::decay_t<decltype(o.*member)>;
    if constexpr (std::is_same_v<T, std::vector<double>>) {
      const int want = field_size(model, size);
      const auto& v = o.*member;
      if (want >= 0 && v.size() != static_cast<std::size_t>(want))
        throw std::invalid_argument("RunOptions." + std::string(name) + " has " +
                                    std::to_string(v.size()) + " values; model " + model.name +
                                    " needs " + size_name(size) + " = " + std::to_string(want));
    }
  });
  check_enum("road_kind", o.road_kind, 2, "RoadKind.NONE (0), STEP (1), SINE (2)");
  check_enum("integrator", o.integrator, 2, "Integrator.RK4 (0), HEUN (1), SEMI_IMPLICIT_EULER (2)");
  check_enum("plant", o.plant, 1, "PlantVariant.FLEXIBLE (0), RIGID (1)");
  {
    const int v = stage_variant(o.plant, o.nominal);
    if (model.f_rhs[v] < 0 || model.f_rhs_aux[v] < 0)
      throw std::invalid_argument(
          "model " + model.name + ": this run (plant, nominal) calls " + kStageFunctions[v] +
          ", which its library " + model.library + " does not hold (a variant group compiled "
          "on first use: smic.simulate builds it; or smic.compile_model(spec, variants=\"all\"))");
  }
  check_enum("control", o.control, 2, "ControlMode.CONTINUOUS (0), ZOH (1), FIXED (2)");
  if (!(o.dt > 0.0) || !std::isfinite(o.dt)) bad("dt", fmt(o.dt), "must be finite and > 0 [s]");
  if (o.nsteps < 0) bad("nsteps", std::to_string(o.nsteps), "must be >= 0");
  if (o.record_every < 1) bad("record_every", std::to_string(o.record_every), "must be >= 1");
  if (o.hold_every < 1) bad("hold_every", std::to_string(o.hold_every), "must be >= 1");
  if (!(o.state_bound > 0.0)) bad("state_bound", fmt(o.state_bound), "must be > 0");
  for (std::size_t i = 0; i < o.blends.size(); ++i) {
    const Blend& b = o.blends[i];
    const std::string f = "blends[" + std::to_string(i) + "]";
    if (b.row < 0 || b.row >= model.m)
      bad(f + ".row", std::to_string(b.row),
          "must be a task row in [0, " + std::to_string(model.m) + ")");
    if (!(b.T > 0.0)) bad(f + ".T", fmt(b.T), "must be > 0 [s]");
    if (b.kind != 0 && b.kind != 1)
      bad(f + ".kind", std::to_string(b.kind), "must be 0 (velocity blend) or 1 (position move)");
  }
  if (!(o.min_dls_ratio >= 0.0 && o.min_dls_ratio < 1.0))  // also rejects NaN
    bad("min_dls_ratio", fmt(o.min_dls_ratio), "must be in [0, 1) (0: off)");
  check_enum("limits", o.limits, 2, "LimitMode.OFF (0), WARN (1), STOP (2)");
  if (o.limits != LimitMode::kOff) {
    const std::size_t want = static_cast<std::size_t>(model.nq + model.nv);
    for (const auto* f : {&o.limit_lower, &o.limit_upper})
      if (f->size() != want)
        bad(f == &o.limit_lower ? "limit_lower" : "limit_upper",
            std::to_string(f->size()) + " values",
            "needs nq + nv = " + std::to_string(want) + " bounds of [q, v] unless limits is OFF");
    for (std::size_t i = 0; i < want; ++i)
      if (!(o.limit_lower[i] <= o.limit_upper[i]))  // also rejects NaN
        bad("limit_lower[" + std::to_string(i) + "]", fmt(o.limit_lower[i]),
            "must be <= limit_upper[" + std::to_string(i) + "] = " + fmt(o.limit_upper[i]));
  }
  if (o.min_dls_ratio > 0.0 && (model.aux_sigma_min < 0 || model.pc_k_m < 0))
    bad("min_dls_ratio", fmt(o.min_dls_ratio),
        "model " + model.name + " has no aux channel jac.sigma_min or no k_m in pc; use 0 (off)");
}

std::string to_text(const RunOptions& o) {
  std::ostringstream out;
  for_each_field([&](const char* name, auto member, FieldSize, const char*) {
    using T = std::decay_t<decltype(o.*member)>;
    const auto& v = o.*member;
    out << name;
    if constexpr (std::is_same_v<T, std::vector<double>>) {
      out << ' ' << v.size();
      for (double x : v) out << ' ' << fmt(x);
    } else if constexpr (std::is_same_v<T, std::vector<Blend>>) {
      out << ' ' << 5 * v.size();
      for (const Blend& b : v)
        out << ' ' << b.row << ' ' << fmt(b.t0) << ' ' << fmt(b.dv) << ' ' << fmt(b.T) << ' '
            << b.kind;
    } else if constexpr (std::is_floating_point_v<T>) {
      out << " 1 " << fmt(v);
    } else {  // integers, bools, enums
      out << " 1 " << static_cast<long long>(v);
    }
    out << '\n';
  });
  return out.str();
}

RunOptions from_text(const std::string& text, const std::string& where) {
  RunOptions o;
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ls(line);
    std::string key;
    if (!(ls >> key)) continue;
    const std::string at = where + ":" + std::to_string(lineno) + ": record '" + key + "'";
    long n = -1;
    ls >> n;
    std::vector<double> vals;
    std::string tok;
    while (ls >> tok) {
      char* end = nullptr;
      vals.push_back(std::strtod(tok.c_str(), &end));  // accepts nan / inf
      if (*end != '\0') throw std::invalid_argument(at + ": '" + tok + "' is not a number");
    }
    if (n < 0 || static_cast<long>(vals.size()) != n)
      throw std::invalid_argument(at + " announces " + std::to_string(n) + " values, has " +
                                  std::to_string(vals.size()));
    bool known = false;
    for_each_field([&](const char* name, auto member, FieldSize, const char*) {
      if (key != name) return;
      known = true;
      using T = std::decay_t<decltype(o.*member)>;
      auto& v = o.*member;
      if constexpr (std::is_same_v<T, std::vector<double>>) {
        v = vals;
      } else if constexpr (std::is_same_v<T, std::vector<Blend>>) {
        if (vals.size() % 5 != 0)
          throw std::invalid_argument(at + ": " + std::to_string(vals.size()) +
                                      " values, not 5 per blend (row, t0, dv, T, kind)");
        v.clear();
        for (std::size_t i = 0; i < vals.size(); i += 5) {
          for (std::size_t j : {i, i + 4})  // integers: a fractional or huge value is an error
            if (!(std::abs(vals[j]) < 1e9 && vals[j] == std::floor(vals[j])))
              throw std::invalid_argument(at + ": " + fmt(vals[j]) + " is not an integer");
          v.push_back({static_cast<int>(vals[i]), vals[i + 1], vals[i + 2], vals[i + 3],
                       static_cast<int>(vals[i + 4])});
        }
      } else {
        if (vals.size() != 1) throw std::invalid_argument(at + " must hold 1 value");
        if constexpr (std::is_floating_point_v<T>) {
          v = vals[0];
        } else {
          if (!(std::abs(vals[0]) < 9e15 && vals[0] == std::floor(vals[0])))
            throw std::invalid_argument(at + ": " + fmt(vals[0]) + " is not an integer");
          v = static_cast<T>(static_cast<long long>(vals[0]));
        }
      }
    });
    if (!known) throw std::invalid_argument(at + ": not a RunOptions field");
  }
  return o;
}

}  // namespace smic
