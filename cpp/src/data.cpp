// smic: Data allocation, consistency check, reference and road-input profiles.
#include <cmath>
#include <stdexcept>
#include <string>

#include "smic/data.hpp"

namespace smic {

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
  d.x0.assign(model.nq + model.nv, 0.0);
  d.x.assign(model.nx, 0.0);
  d.hold.assign(1 + model.nslow, 0.0);
  d.z_held.assign(2 * model.m, 0.0);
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

void check(const Model& model, const Data& d) {
  validate(model, d);
  if (d.x.size() != static_cast<std::size_t>(model.nx))
    throw std::invalid_argument("Data.x has " + std::to_string(d.x.size()) + " values; model " +
                                model.name + " needs nx = " + std::to_string(model.nx));
}

void configure(const Model& model, const RunOptions& opts, Data& d) {
  validate(model, opts);
  static_cast<RunOptions&>(d) = opts;  // one assignment: no field list to keep in step
}

Data make_run_data(const Model& model, const RunOptions& opts) {
  Data d = make_data(model);
  configure(model, opts, d);
  return d;
}

void eval_reference(const Model& model, Data& d, double t) {
  eval_reference(model, d, t, d.ref.data(), 1);
}

void eval_reference(const Model& model, const RunOptions& d, double t, double* out,
                    int stride) {
  const int m = model.m;
  // element i of [x_d, x_d_dot, x_d_ddot, F_d] at out[i * stride]
  auto xd = [&](int r) -> double& { return out[r * stride]; };
  auto vd = [&](int r) -> double& { return out[(m + r) * stride]; };
  auto ad = [&](int r) -> double& { return out[(2 * m + r) * stride]; };
  for (int r = 0; r < m; ++r) {
    xd(r) = d.ref_x0[r] + d.ref_v0[r] * t;
    vd(r) = d.ref_v0[r];
    ad(r) = 0.0;
    out[(3 * m + r) * stride] = d.F_d[r];
  }
  add_blends(model, d, t, out, stride);
}

void add_blends(const Model& model, const RunOptions& d, double t, double* out, int stride) {
  const int m = model.m;
  auto xd = [&](int r) -> double& { return out[r * stride]; };
  auto vd = [&](int r) -> double& { return out[(m + r) * stride]; };
  auto ad = [&](int r) -> double& { return out[(2 * m + r) * stride]; };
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
      xd(b.row) += b.dv * b.T * (Si + (s > 1.0 ? s - 1.0 : 0.0));
      vd(b.row) += b.dv * S;
      ad(b.row) += b.dv * dS / b.T;
    } else {  // position move dx S(u): S' and S'' = 60u - 180u^2 + 120u^3
      const double ddS = s < 1.0 ? 60 * u - 180 * u2 + 120 * u3 : 0.0;
      xd(b.row) += b.dv * S;
      vd(b.row) += b.dv * dS / b.T;
      ad(b.row) += b.dv * ddS / (b.T * b.T);
    }
  }
}

void eval_road(const Model& model, Data& d, double t) {
  eval_road(model, d, t, d.road.data(), 1);
}

void eval_road(const Model& model, const RunOptions& d, double t, double* out, int stride) {
  const int ny = model.ny;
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
    out[i * stride] = v;
    out[(ny + i) * stride] = vd;
    out[(2 * ny + i) * stride] = vdd;
  }
}

}  // namespace smic
