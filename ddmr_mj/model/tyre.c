// ddmr_mj.tyre: an explicit tyre force for wheels rolling on the floor plane z = 0.
//
// A MuJoCo passive-force engine plugin (docs/ground_truth.md, "The explicit tyre"). MuJoCo's
// convex contact can only slide by moving apart along the normal, so a skid-steer, which
// slides its wheels sideways in every turn, hops: its wheels leave the floor in a fifth of
// the eight's wheel-steps, and the plant does not converge in the physics step
// (experiments/contact_hop.py). The tyres' own MuJoCo contacts are turned off in the MJCF
// (contype = conaffinity = 0) and this plugin applies, at each physics step, at each
// contact point of each tyre, a point of depth d = -z below the floor plane:
//
//   normal      N = max(k d - c dz/dt, 0)                while d > 0, else no force
//   tangential  F = -mu N v / sqrt(|v|^2 + eps^2)          v: the contact point's velocity
//                                                          in the floor plane
//
// The contact points: a sphere (radius r) has one, r below its centre, and carries the
// whole k and c. A cylinder (radius r, half-length h, axis a: a wheel's disc) has two, the
// lowest points of its two rims, c + r u +- h a with u the unit vector in the disc's plane
// pointing most downward; a capsule has two, r below the ends of its segment, c +- h a.
// Each of the two carries k/2 and c/2, so a level tyre gets the sphere's force, and a
// tilted one a roll stiffness. The force acts at (x, y, 0) below the contact point.
//
// With the optional config "lateral_friction" (mu_t / mu), "cornering_slip" (alpha*, rad)
// or "longitudinal_slip" (kappa*, a slip ratio) the friction is anisotropic, in the wheel's
// own frame (l along its heading, the floor-plane direction normal to its hinge's axis; t
// across it):
//
//   u_l = v_l / max(eps, kappa* |V_l|),  u_t = v_t / max(eps, alpha* |V_l|),
//   F_l = -mu N u_l / sqrt(u_l^2 + u_t^2 + 1),   F_t = -mu_t N u_t / sqrt(u_l^2 + u_t^2 + 1)
//
// V_l the wheel centre's forward speed (kappa* and alpha* 0 when not given), so that below
// a slip angle of about alpha* the lateral force is linear in the slip angle (a cornering
// stiffness of mu_t / alpha* per unit load, as a brush tyre's linear region), below a slip
// ratio of about kappa* the longitudinal force is linear in the slip ratio, and above them
// both saturate on an ellipse of friction. Without any of the three the law is the
// isotropic one above, computed as it always was.
//
// k, c and eps are the instance's config attributes "stiffness" (N/m), "damping" (N s/m)
// and "slip_eps" (m/s); mu is the tyre geom's sliding friction (geom_friction[0], so a
// perturbed friction reaches the tyre); r (and h) are geom_size; the tyres are the
// space-separated geom names of "tyres". The force acts on the tyre's body, through
// mj_applyFT into qfrc_passive.
//
// Built and loaded by ddmr_mj.tyre (ddmr_mj/tyre.py) against the installed MuJoCo.

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define TYRE_MAX 16

typedef struct {
  int ntyre;
  int geom[TYRE_MAX];
  int body[TYRE_MAX];
  int joint[TYRE_MAX];  // the tyre body's hinge (its spin axis), or -1
  mjtNum stiffness, damping, eps, eps2;
  int anisotropic;
  mjtNum lateral_friction, cornering_slip, longitudinal_slip;
  mjtNum implicit;  // theta of the linearised theta-method; 0: explicit
  const mjModel* model;  // the model the above were read from
} Tyres;

static const char* attributes[] = {"tyres", "stiffness", "damping", "slip_eps",
                                   "lateral_friction", "cornering_slip", "implicit",
                                   "longitudinal_slip"};

static int parse_number(const mjModel* m, int instance, const char* key, int optional,
                        mjtNum* out) {
  const char* text = mj_getPluginConfig(m, instance, key);
  char* end = NULL;
  double value;
  if (!text || !*text) {
    if (optional) return 1;
    mju_warning("ddmr_mj.tyre: config '%s' is missing", key);
    return -1;
  }
  value = strtod(text, &end);
  while (end && (*end == ' ' || *end == '\t')) end++;
  if (!end || *end != '\0' || !(value > 0) || !isfinite(value)) {
    mju_warning("ddmr_mj.tyre: config '%s' must be a positive number, not '%s'", key, text);
    return -1;
  }
  *out = value;
  return 0;
}

static int parse_positive(const mjModel* m, int instance, const char* key, mjtNum* out) {
  return parse_number(m, instance, key, 0, out);
}

// With "implicit", the plugin's state holds the force each contact point applied at the
// previous step: three numbers for each of two points per tyre.
static int tyre_nstate(const mjModel* m, int instance) {
  const char* names = mj_getPluginConfig(m, instance, "tyres");
  const char* implicit = mj_getPluginConfig(m, instance, "implicit");
  int n = 0;
  if (!implicit || !*implicit || !names) return 0;
  while (*names) {
    while (*names == ' ' || *names == '\t') names++;
    if (!*names) break;
    n++;
    names += strcspn(names, " \t");
  }
  return 6 * n;
}

static int hinge_of(const mjModel* m, int body) {
  int j;
  for (j = m->body_jntadr[body]; j >= 0 && j < m->body_jntadr[body] + m->body_jntnum[body];
       j++) {
    if (m->jnt_type[j] == mjJNT_HINGE) return j;
  }
  return -1;
}

// Reads the instance's config and tyre geoms from m into t (0), or warns (-1). A batch
// (mujoco.batch) runs many models, each with its own config (a robot's drawn lateral
// friction and cornering slip), on one mjData's plugin data, so tyre_compute calls this
// again whenever it is handed another model than the one t was read from.
static int read_config(const mjModel* m, int instance, Tyres* t) {
  const char* names = mj_getPluginConfig(m, instance, "tyres");
  int lateral, cornering, implicit, longitudinal;
  char name[256];
  t->ntyre = 0;
  t->model = 0;
  if (parse_positive(m, instance, "stiffness", &t->stiffness) ||
      parse_positive(m, instance, "damping", &t->damping) ||
      parse_positive(m, instance, "slip_eps", &t->eps)) {
    return -1;
  }
  t->eps2 = t->eps * t->eps;
  t->lateral_friction = 1;
  t->cornering_slip = 0;
  lateral = parse_number(m, instance, "lateral_friction", 1, &t->lateral_friction);
  cornering = parse_number(m, instance, "cornering_slip", 1, &t->cornering_slip);
  t->longitudinal_slip = 0;
  longitudinal = parse_number(m, instance, "longitudinal_slip", 1, &t->longitudinal_slip);
  t->implicit = 0;
  implicit = parse_number(m, instance, "implicit", 1, &t->implicit);
  if (lateral < 0 || cornering < 0 || implicit < 0 || longitudinal < 0) return -1;
  if (t->implicit > 1) {
    mju_warning("ddmr_mj.tyre: config 'implicit' must be in (0, 1], not %g", t->implicit);
    return -1;
  }
  t->anisotropic = lateral == 0 || cornering == 0 || longitudinal == 0;
  while (names && *names) {
    size_t n;
    int g, type;
    while (*names == ' ' || *names == '\t') names++;
    n = strcspn(names, " \t");
    if (n == 0) break;
    if (n >= sizeof(name) || t->ntyre == TYRE_MAX) {
      mju_warning("ddmr_mj.tyre: too many tyres, or a name over 255 characters");
      return -1;
    }
    memcpy(name, names, n);
    name[n] = '\0';
    names += n;
    g = mj_name2id(m, mjOBJ_GEOM, name);
    type = g < 0 ? -1 : m->geom_type[g];
    if (type != mjGEOM_SPHERE && type != mjGEOM_CYLINDER && type != mjGEOM_CAPSULE) {
      mju_warning("ddmr_mj.tyre: '%s' is not a sphere, cylinder or capsule geom of the model",
                  name);
      return -1;
    }
    t->geom[t->ntyre] = g;
    t->body[t->ntyre] = m->geom_bodyid[g];
    t->joint[t->ntyre] = hinge_of(m, m->geom_bodyid[g]);
    if (t->anisotropic && t->joint[t->ntyre] < 0) {
      mju_warning("ddmr_mj.tyre: '%s' has no hinge joint, so no heading for the anisotropic "
                  "friction", name);
      return -1;
    }
    t->ntyre++;
  }
  if (t->ntyre == 0) {
    mju_warning("ddmr_mj.tyre: config 'tyres' names no geom");
    return -1;
  }
  t->model = m;
  return 0;
}

static int tyre_init(const mjModel* m, mjData* d, int instance) {
  Tyres* t = (Tyres*)calloc(1, sizeof(Tyres));
  if (!t) return -1;
  if (read_config(m, instance, t)) {
    free(t);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)t;
  return 0;
}

static void tyre_destroy(mjData* d, int instance) {
  free((Tyres*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void tyre_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  Tyres* t = (Tyres*)malloc(sizeof(Tyres));
  if (t) memcpy(t, (const Tyres*)src->plugin_data[instance], sizeof(Tyres));
  dest->plugin_data[instance] = (uintptr_t)t;
}

static void tyre_reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  int n = m->plugin_statenum[instance];
  if (n > 0) mju_zero(state, n);
}

// The friction force (fx, fy) of one contact point with floor-plane slip (sx, sy) and
// normal load `normal`, for tyre i whose centre moves at `centre_vel` (world axes).
static void friction(const mjModel* m, const mjData* d, const Tyres* t, int i, mjtNum sx,
                     mjtNum sy, mjtNum normal, const mjtNum* centre_vel, mjtNum* f) {
  mjtNum mu = m->geom_friction[3 * t->geom[i]];
  mjtNum lx = 0, ly = 0, norm = 0, scale;
  if (t->anisotropic) {
    const mjtNum* axis = d->xaxis + 3 * t->joint[i];
    lx = -axis[1];
    ly = axis[0];
    norm = sqrt(lx * lx + ly * ly);
  }
  if (!t->anisotropic || norm < 1e-9) {  // isotropic (or a vertical hinge: no heading)
    scale = -mu * normal / sqrt(sx * sx + sy * sy + t->eps2);
    f[0] = scale * sx;
    f[1] = scale * sy;
    return;
  }
  {
    mjtNum vl, vt, forward, eps_t, eps_l, ul, ut;
    lx /= norm;
    ly /= norm;
    vl = sx * lx + sy * ly;
    vt = -sx * ly + sy * lx;
    forward = fabs(centre_vel[0] * lx + centre_vel[1] * ly);
    eps_t = t->cornering_slip * forward;
    if (eps_t < t->eps) eps_t = t->eps;
    eps_l = t->longitudinal_slip * forward;
    if (eps_l < t->eps) eps_l = t->eps;
    ul = vl / eps_l;
    ut = vt / eps_t;
    scale = -normal / sqrt(ul * ul + ut * ut + 1);
    ul *= scale * mu;
    ut *= scale * mu * t->lateral_friction;
    f[0] = ul * lx - ut * ly;
    f[1] = ul * ly + ut * lx;
  }
}

// One contact point: where it is, how deep, how fast, and on which tyre.
typedef struct {
  int tyre;
  int slot;          // 2 tyre + side: where the previous step's force is kept
  mjtNum share;      // of the stiffness and damping: 1 for a sphere, 1/2 per rim or end
  mjtNum depth;      // below the floor, m
  mjtNum vel[3];     // the point's velocity, world axes
  mjtNum centre[3];  // the tyre centre's linear velocity (the wheel's forward speed)
  mjtNum point[3];   // where the force acts: (x, y, 0)
  mjtNum force[3];
} Contact;

#define CONTACT_MAX (2 * TYRE_MAX)

// The force of one contact point at velocity v and depth `depth`; 0 if it does not push.
static int point_force(const mjModel* m, const mjData* d, const Tyres* t, const Contact* c,
                       const mjtNum* v, mjtNum depth, mjtNum* f) {
  mjtNum normal = c->share * (t->stiffness * depth - t->damping * v[2]);
  if (depth <= 0 || normal <= 0) {
    f[0] = f[1] = f[2] = 0;
    return 0;
  }
  friction(m, d, t, c->tyre, v[0], v[1], normal, c->centre, f);
  f[2] = normal;
  return 1;
}

// The contact points of tyre i (a sphere's one, a cylinder's or capsule's two), with the
// explicit force of each; returns how many were added to `out`.
static int contacts_of(const mjModel* m, const mjData* d, const Tyres* t, int i,
                       Contact* out) {
  int g = t->geom[i], n = 0, side, k;
  const mjtNum* centre = d->geom_xpos + 3 * g;
  mjtNum vel[6];
  if (m->geom_type[g] == mjGEOM_SPHERE) {
    Contact* c = out;
    c->depth = m->geom_size[3 * g] - centre[2];
    if (c->depth <= 0) return 0;
    // The velocity at the sphere's centre (rotation first, world axes), then at the
    // contact point, centre[2] below it: v + w x (0, 0, -z).
    mj_objectVelocity(m, d, mjOBJ_GEOM, g, vel, 0);
    c->tyre = i;
    c->slot = 2 * i;
    c->share = 1;
    c->vel[0] = vel[3] - vel[1] * centre[2];
    c->vel[1] = vel[4] + vel[0] * centre[2];
    c->vel[2] = vel[5];
    for (k = 0; k < 3; k++) c->centre[k] = vel[3 + k];
    c->point[0] = centre[0];
    c->point[1] = centre[1];
    c->point[2] = 0;
    return point_force(m, d, t, c, c->vel, c->depth, c->force);
  }
  {
    // Two contact points, one per rim (cylinder) or per end (capsule), each with half
    // the stiffness and damping.
    const mjtNum* mat = d->geom_xmat + 9 * g;
    mjtNum a[3] = {mat[2], mat[5], mat[8]};
    mjtNum r = m->geom_size[3 * g], h = m->geom_size[3 * g + 1];
    mjtNum down[3] = {0, 0, -r};
    if (m->geom_type[g] == mjGEOM_CYLINDER) {
      // -z projected on the disc's plane: (a_z a_x, a_z a_y, a_z^2 - 1), normalised.
      mjtNum u[3] = {a[2] * a[0], a[2] * a[1], a[2] * a[2] - 1};
      mjtNum norm = sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
      if (norm < 1e-9) return 0;  // the disc lies flat: not a wheel
      for (k = 0; k < 3; k++) down[k] = r * u[k] / norm;
    }
    mj_objectVelocity(m, d, mjOBJ_GEOM, g, vel, 0);
    for (side = -1; side <= 1; side += 2) {
      Contact* c = out + n;
      mjtNum off[3];
      for (k = 0; k < 3; k++) off[k] = down[k] + side * h * a[k];
      c->depth = -(centre[2] + off[2]);
      if (c->depth <= 0) continue;
      c->tyre = i;
      c->slot = 2 * i + (side > 0);
      c->share = 0.5;
      // v + w x off at the contact point.
      c->vel[0] = vel[3] + vel[1] * off[2] - vel[2] * off[1];
      c->vel[1] = vel[4] + vel[2] * off[0] - vel[0] * off[2];
      c->vel[2] = vel[5] + vel[0] * off[1] - vel[1] * off[0];
      for (k = 0; k < 3; k++) c->centre[k] = vel[3 + k];
      c->point[0] = centre[0] + off[0];
      c->point[1] = centre[1] + off[1];
      c->point[2] = 0;
      n += point_force(m, d, t, c, c->vel, c->depth, c->force);
    }
    return n;
  }
}

// Solve a x = b in place (b becomes x) for an n x n row-major a, by Gaussian elimination
// with partial pivoting; returns 0 if a is singular.
static int solve(mjtNum* a, mjtNum* b, int n) {
  int i, j, k;
  for (k = 0; k < n; k++) {
    int p = k;
    for (i = k + 1; i < n; i++) {
      if (fabs(a[i * n + k]) > fabs(a[p * n + k])) p = i;
    }
    if (a[p * n + k] == 0) return 0;
    if (p != k) {
      for (j = 0; j < n; j++) {
        mjtNum x = a[k * n + j];
        a[k * n + j] = a[p * n + j];
        a[p * n + j] = x;
      }
      {
        mjtNum x = b[k];
        b[k] = b[p];
        b[p] = x;
      }
    }
    for (i = k + 1; i < n; i++) {
      mjtNum f = a[i * n + k] / a[k * n + k];
      if (f == 0) continue;
      for (j = k; j < n; j++) a[i * n + j] -= f * a[k * n + j];
      b[i] -= f * b[k];
    }
  }
  for (k = n - 1; k >= 0; k--) {
    for (j = k + 1; j < n; j++) b[k] -= a[k * n + j] * b[j];
    b[k] /= a[k * n + k];
  }
  return 1;
}

// The linearised theta-method (docs/ground_truth.md, "The implicit tyre"): the forces F
// the contacts apply over the step are those at the velocity theta of the way through
// it, v + theta dv, with the spring's depth following the normal velocity. The points'
// velocity changes by dv = dt (b + A F) over the step: A = J M^-1 J' their inverse
// inertia, b their acceleration from every other force, estimated as the previous step's
// J qacc less A F_prev (F_prev the forces the points applied then, kept in the plugin's
// state). Linearised: (I + theta dt K A) F = F0 - theta dt K b, K = -dF/dv by central
// differences, F0 the forces at v with the depth theta dt vz ahead. In a steady state
// (qacc = 0, F = F_prev) F = F0: the scheme changes the transients, not the equilibria.
static void implicit_forces(const mjModel* m, mjData* d, const Tyres* t, Contact* c,
                            int nc, const mjtNum* previous) {
  int nv = m->nv, n = 3 * nc, i, j, k;
  mjtNum dt = m->opt.timestep, theta = t->implicit;
  mjtNum *jac, *minv, *a, *kmat, *lhs, *rhs, *b, *fprev;
  mj_markStack(d);
  jac = mj_stackAllocNum(d, n * nv);
  minv = mj_stackAllocNum(d, n * nv);
  a = mj_stackAllocNum(d, n * n);
  kmat = mj_stackAllocNum(d, n * n);
  lhs = mj_stackAllocNum(d, n * n);
  rhs = mj_stackAllocNum(d, n);
  b = mj_stackAllocNum(d, n);
  fprev = mj_stackAllocNum(d, n);
  for (i = 0; i < nc; i++) {
    mj_jac(m, d, jac + 3 * i * nv, NULL, c[i].point, t->body[c[i].tyre]);
    mju_copy3(fprev + 3 * i, previous + 3 * c[i].slot);
  }
  mj_solveM(m, d, minv, jac, n);  // rows: M^-1 J' columns
  for (i = 0; i < n; i++) {
    for (j = 0; j < n; j++) a[i * n + j] = mju_dot(jac + i * nv, minv + j * nv, nv);
  }
  // b = J qacc_prev - A F_prev: the points' acceleration from everything but the tyres.
  for (i = 0; i < n; i++) {
    b[i] = mju_dot(jac + i * nv, d->qacc, nv) - mju_dot(a + i * n, fprev, n);
  }
  mju_zero(kmat, n * n);
  for (i = 0; i < nc; i++) {
    mjtNum f0[3];
    // The forces at v, with the depth theta dt vz ahead (the spring's part of the step).
    point_force(m, d, t, c + i, c[i].vel, c[i].depth - theta * dt * c[i].vel[2], f0);
    for (k = 0; k < 3; k++) {
      mjtNum vp[3], vm[3], fp[3], fm[3];
      mjtNum h = 1e-6 + 1e-6 * fabs(c[i].vel[k]);
      int r;
      mju_copy3(vp, c[i].vel);
      mju_copy3(vm, c[i].vel);
      vp[k] += h;
      vm[k] -= h;
      point_force(m, d, t, c + i, vp, c[i].depth - theta * dt * vp[2], fp);
      point_force(m, d, t, c + i, vm, c[i].depth - theta * dt * vm[2], fm);
      for (r = 0; r < 3; r++) kmat[(3 * i + r) * n + 3 * i + k] = -(fp[r] - fm[r]) / (2 * h);
    }
    mju_copy3(rhs + 3 * i, f0);
  }
  // rhs = F0 - theta dt K b; lhs = I + theta dt K A
  for (i = 0; i < n; i++) rhs[i] -= theta * dt * mju_dot(kmat + i * n, b, n);
  mju_mulMatMat(lhs, kmat, a, n, n, n);
  mju_scl(lhs, lhs, theta * dt, n * n);
  for (i = 0; i < n; i++) lhs[i * n + i] += 1;
  if (solve(lhs, rhs, n)) {
    for (i = 0; i < nc; i++) mju_copy3(c[i].force, rhs + 3 * i);
  }
  mj_freeStack(d);
}

static void tyre_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  Tyres* t = (Tyres*)d->plugin_data[instance];
  Contact contacts[CONTACT_MAX];
  mjtNum torque[3] = {0, 0, 0};
  int i, nc = 0;
  if (!t || !(capability_bit & mjPLUGIN_PASSIVE)) return;
  if (t->model != m && read_config(m, instance, t)) return;  // warned: no tyre forces
  for (i = 0; i < t->ntyre; i++) nc += contacts_of(m, d, t, i, contacts + nc);
  if (t->implicit > 0) {
    mjtNum* previous = d->plugin_state + m->plugin_stateadr[instance];
    if (nc > 0) implicit_forces(m, d, t, contacts, nc, previous);
    mju_zero(previous, 6 * t->ntyre);
    for (i = 0; i < nc; i++) mju_copy3(previous + 3 * contacts[i].slot, contacts[i].force);
  }
  for (i = 0; i < nc; i++) {
    mj_applyFT(m, d, contacts[i].force, torque, contacts[i].point, t->body[contacts[i].tyre],
               d->qfrc_passive);
  }
}

mjPLUGIN_LIB_INIT(ddmr_mj_tyre) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = "ddmr_mj.tyre";
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = sizeof(attributes) / sizeof(attributes[0]);
  plugin.attributes = attributes;
  plugin.nstate = tyre_nstate;
  plugin.init = tyre_init;
  plugin.destroy = tyre_destroy;
  plugin.copy = tyre_copy;
  plugin.reset = tyre_reset;
  plugin.compute = tyre_compute;
  mjp_registerPlugin(&plugin);
}
