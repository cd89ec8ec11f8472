// smic: Data allocation, consistency check, reference and road-input profiles.
#include <cmath>
#include <stdexcept>
#include <string>

#include "smic/data.hpp"

namespace smic {

const char* to_string(Status s) {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kNonFinite: return "non-finite state";
    case Status::kStateBound: return "state bound exceeded";
    case Status::kEvalError: return "generated function error";
    case Status::kIllConditioned: return "ill-conditioned task Jacobian";
  }
  return "unknown";
}

Data make_data(const Model& model) {
  Data d;
  d.p.assign(model.np, 0.0);
  d.pm.assign(model.np, 0.0);
  d.pc.assign(model.npc, 0.0);
  d.pe.assign(model.npe, 0.0);
  d.ref_x0.assign(model.m, 0.0);
  d.ref_v0.assign(model.m, 0.0);
  d.F_d.assign(model.m, 0.0);
  d.road_amp.assign(model.ny, 0.0);
  d.u_fixed.assign(model.nslow, 0.0);
  d.x.assign(model.nx, 0.0);
  d.hold.assign(1 + model.nslow, 0.0);
  for (auto* v : {&d.k1, &d.k2, &d.k3, &d.k4, &d.xs}) v->assign(model.nx, 0.0);
  d.ref.assign(4 * model.m, 0.0);
  d.road.assign(3 * model.ny, 0.0);
  d.aux.assign(model.naux, 0.0);
  d.arg.assign(model.sz_arg, nullptr);
  d.res.assign(model.sz_res, nullptr);
  d.iw.assign(model.sz_iw > 0 ? model.sz_iw : 1, 0);
  d.w.assign(model.sz_w > 0 ? model.sz_w : 1, 0.0);
  return d;
}

namespace {
void expect(const char* field, std::size_t got, int want) {
  if (got != static_cast<std::size_t>(want))
    throw std::invalid_argument(std::string("Data.") + field + " has size " +
                                std::to_string(got) + ", the model needs " +
                                std::to_string(want));
}
}  // namespace

void check(const Model& model, const Data& d) {
  expect("p", d.p.size(), model.np);
  expect("pm", d.pm.size(), model.np);
  expect("pc", d.pc.size(), model.npc);
  expect("pe", d.pe.size(), model.npe);
  expect("ref_x0", d.ref_x0.size(), model.m);
  expect("ref_v0", d.ref_v0.size(), model.m);
  expect("F_d", d.F_d.size(), model.m);
  expect("road_amp", d.road_amp.size(), model.ny);
  expect("u_fixed", d.u_fixed.size(), model.nslow);
  expect("x", d.x.size(), model.nx);
  if (!(d.dt > 0.0) || !std::isfinite(d.dt))
    throw std::invalid_argument("Data.dt must be finite and > 0, got " + std::to_string(d.dt));
  if (d.hold_every < 1)
    throw std::invalid_argument("Data.hold_every must be >= 1, got " +
                                std::to_string(d.hold_every));
  for (const Blend& b : d.blends) {
    if (b.row < 0 || b.row >= model.m)
      throw std::invalid_argument("Blend.row " + std::to_string(b.row) + " outside [0, " +
                                  std::to_string(model.m) + ")");
    if (!(b.T > 0.0))
      throw std::invalid_argument("Blend.T must be > 0, got " + std::to_string(b.T));
    if (b.kind != 0 && b.kind != 1)
      throw std::invalid_argument("Blend.kind must be 0 (velocity) or 1 (position), got " +
                                  std::to_string(b.kind));
  }
  if (!(d.min_dls_ratio >= 0.0 && d.min_dls_ratio < 1.0))  // also rejects NaN
    throw std::invalid_argument("Data.min_dls_ratio must be in [0, 1) (0: off), got " +
                                std::to_string(d.min_dls_ratio));
  if (d.min_dls_ratio > 0.0) {
    if (d.dls_sigma < 0 || d.dls_sigma >= model.naux)
      throw std::invalid_argument("Data.dls_sigma (aux index of jac.sigma_min) " +
                                  std::to_string(d.dls_sigma) + " outside [0, " +
                                  std::to_string(model.naux) + ")");
    if (d.dls_k_m < 0 || d.dls_k_m >= model.npc)
      throw std::invalid_argument("Data.dls_k_m (index of k_m in pc) " +
                                  std::to_string(d.dls_k_m) + " outside [0, " +
                                  std::to_string(model.npc) + ")");
  }
}

void eval_reference(const Model& model, Data& d, double t) {
  const int m = model.m;
  double* xd = d.ref.data();
  double* vd = xd + m;
  double* ad = xd + 2 * m;
  for (int r = 0; r < m; ++r) {
    xd[r] = d.ref_x0[r] + d.ref_v0[r] * t;
    vd[r] = d.ref_v0[r];
    ad[r] = 0.0;
    xd[3 * m + r] = d.F_d[r];
  }
  // quintic smoothstep velocity blends: S = 10u^3 - 15u^4 + 6u^5, its integral Si, slope S'
  for (const Blend& b : d.blends) {
    if (t <= b.t0) continue;
    const double s = (t - b.t0) / b.T;
    const double u = s < 1.0 ? s : 1.0;
    const double u2 = u * u, u3 = u2 * u, u4 = u3 * u;
    const double S = 10 * u3 - 15 * u4 + 6 * u4 * u;
    const double Si = 2.5 * u4 - 3 * u4 * u + u4 * u2;
    const double dS = s < 1.0 ? 30 * u2 - 60 * u3 + 30 * u4 : 0.0;
    if (b.kind == 0) {  // velocity blend
      xd[b.row] += b.dv * b.T * (Si + (s > 1.0 ? s - 1.0 : 0.0));
      vd[b.row] += b.dv * S;
      ad[b.row] += b.dv * dS / b.T;
    } else {  // position move dx S(u): S' and S'' = 60u - 180u^2 + 120u^3
      const double ddS = s < 1.0 ? 60 * u - 180 * u2 + 120 * u3 : 0.0;
      xd[b.row] += b.dv * S;
      vd[b.row] += b.dv * dS / b.T;
      ad[b.row] += b.dv * ddS / (b.T * b.T);
    }
  }
}

void eval_road(const Model& model, Data& d, double t) {
  const int ny = model.ny;
  double* u = d.road.data();
  for (int i = 0; i < ny; ++i) {
    double v = 0.0, vd = 0.0, vdd = 0.0;
    if (t >= d.road_t0) {
      if (d.road_kind == RoadKind::kStep) {
        v = d.road_amp[i];  // ideal step: derivatives are zero away from the jump
      } else if (d.road_kind == RoadKind::kSine) {
        const double w = 2.0 * M_PI * d.road_freq, ph = w * (t - d.road_t0);
        v = d.road_amp[i] * std::sin(ph);
        vd = d.road_amp[i] * w * std::cos(ph);
        vdd = -d.road_amp[i] * w * w * std::sin(ph);
      }
    }
    u[i] = v;
    u[ny + i] = vd;
    u[2 * ny + i] = vdd;
  }
}

}  // namespace smic
