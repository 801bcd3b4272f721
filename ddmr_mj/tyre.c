// ddmr_mj.tyre: an explicit tyre force for wheels rolling on the floor plane z = 0.
//
// A MuJoCo passive-force engine plugin (docs/ground_truth.md, "The explicit tyre"). MuJoCo's
// convex contact can only slide by moving apart along the normal, so a skid-steer, which
// slides its wheels sideways in every turn, hops: its wheels leave the floor in a fifth of
// the eight's wheel-steps, and the plant does not converge in the physics step
// (experiments/contact_hop.py). The tyres' own MuJoCo contacts are turned off in the MJCF
// (contype = conaffinity = 0) and this plugin applies, at each physics step, to each tyre
// sphere of radius r whose centre is at height z:
//
//   normal      N = max(k (r - z) - c dz/dt, 0)          while r - z > 0, else no force
//   tangential  F = -mu N v / sqrt(|v|^2 + eps^2)          v: the contact point's velocity
//                                                          in the floor plane
//
// k, c and eps are the instance's config attributes "stiffness" (N/m), "damping" (N s/m)
// and "slip_eps" (m/s); mu is the tyre geom's sliding friction (geom_friction[0], so a
// perturbed friction reaches the tyre); r is geom_size[0]; the tyres are the
// space-separated geom names of "tyres". The force acts at the contact point, (x, y, 0)
// below the sphere's centre, on the tyre's body, through mj_applyFT into qfrc_passive.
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
  mjtNum stiffness, damping, eps2;
} Tyres;

static const char* attributes[] = {"tyres", "stiffness", "damping", "slip_eps"};

static int parse_positive(const mjModel* m, int instance, const char* key, mjtNum* out) {
  const char* text = mj_getPluginConfig(m, instance, key);
  char* end = NULL;
  double value;
  if (!text || !*text) {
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

static int tyre_nstate(const mjModel* m, int instance) { return 0; }

static int tyre_init(const mjModel* m, mjData* d, int instance) {
  Tyres* t = (Tyres*)calloc(1, sizeof(Tyres));
  const char* names = mj_getPluginConfig(m, instance, "tyres");
  mjtNum eps;
  char name[256];
  if (!t) return -1;
  if (parse_positive(m, instance, "stiffness", &t->stiffness) ||
      parse_positive(m, instance, "damping", &t->damping) ||
      parse_positive(m, instance, "slip_eps", &eps)) {
    free(t);
    return -1;
  }
  t->eps2 = eps * eps;
  while (names && *names) {
    size_t n;
    int g;
    while (*names == ' ' || *names == '\t') names++;
    n = strcspn(names, " \t");
    if (n == 0) break;
    if (n >= sizeof(name) || t->ntyre == TYRE_MAX) {
      mju_warning("ddmr_mj.tyre: too many tyres, or a name over 255 characters");
      free(t);
      return -1;
    }
    memcpy(name, names, n);
    name[n] = '\0';
    names += n;
    g = mj_name2id(m, mjOBJ_GEOM, name);
    if (g < 0 || m->geom_type[g] != mjGEOM_SPHERE) {
      mju_warning("ddmr_mj.tyre: '%s' is not a sphere geom of the model", name);
      free(t);
      return -1;
    }
    t->geom[t->ntyre] = g;
    t->body[t->ntyre] = m->geom_bodyid[g];
    t->ntyre++;
  }
  if (t->ntyre == 0) {
    mju_warning("ddmr_mj.tyre: config 'tyres' names no geom");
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

static void tyre_reset(const mjModel* m, mjtNum* state, void* data, int instance) {}

static void tyre_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  const Tyres* t = (const Tyres*)d->plugin_data[instance];
  mjtNum vel[6], force[3], torque[3] = {0, 0, 0}, point[3];
  int i;
  if (!t || !(capability_bit & mjPLUGIN_PASSIVE)) return;
  for (i = 0; i < t->ntyre; i++) {
    int g = t->geom[i];
    const mjtNum* centre = d->geom_xpos + 3 * g;
    mjtNum depth = m->geom_size[3 * g] - centre[2];
    mjtNum sx, sy, normal, scale;
    if (depth <= 0) continue;
    // The velocity at the sphere's centre (rotation first, world axes), then at the
    // contact point, centre[2] below it: v + w x (0, 0, -z).
    mj_objectVelocity(m, d, mjOBJ_GEOM, g, vel, 0);
    sx = vel[3] - vel[1] * centre[2];
    sy = vel[4] + vel[0] * centre[2];
    normal = t->stiffness * depth - t->damping * vel[5];
    if (normal <= 0) continue;
    scale = -m->geom_friction[3 * g] * normal / sqrt(sx * sx + sy * sy + t->eps2);
    force[0] = scale * sx;
    force[1] = scale * sy;
    force[2] = normal;
    point[0] = centre[0];
    point[1] = centre[1];
    point[2] = 0;
    mj_applyFT(m, d, force, torque, point, t->body[i], d->qfrc_passive);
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
