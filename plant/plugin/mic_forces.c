/* mic.forces: the plant's forces that MuJoCo does not model natively, as one MuJoCo engine
 * plugin (passive + sensor capabilities). Its constants come from the MJCF's
 * <plugin><instance><config> (written by mic_sffr/plant/model.py from the scenario), so the compiled
 * MJCF is the plant's one description and the native node and the Python reference plant run
 * the same code by construction (both load this library with mj_loadPluginLibrary).
 *
 * Forces (evaluated at every integrator stage, inside mj_passive):
 *  - RCC on end-effector 2: a linear spring-damper between the RCC centre (a site fixed to arm 2's
 *    last link) and the object's grasp point 2, stiffness and damping along the last link's axes;
 *    equal and opposite on the object and on the arm's last link, through grasp point 2. A robot
 *    that holds the object by one pivot alone has none: rcc_site and rcc_body are empty, and the
 *    RCC sensor reads 0;
 *  - the obstacle: a unilateral spring on x at one object site, `wall_site` (frictionless point
 *    contact): grasp point 2, the object's right edge, in the paper's case; its CM in a trace
 *    experiment (scenario key obstacle.contact_point); with obstacle.contact_bodies = "all" also
 *    at every site of the optional `wall_extra_sites` (each link capsule's ends, a wheel's centre,
 *    the base's corners), a point of radius `wall_extra_radii` (the capsule's): penetration
 *    x_site + radius - x_wall, force -k penetration on x at the site's body, at the site's x + radius;
 *  - disturbances: inertial-frame step wrenches on the base (at a body point) and at a joint of an
 *    arm, switched on (latched) once the base CM's x reaches a trigger, checked at the end of every
 *    physics step (the `advance` callback), so a step is integrated with one switch state.
 * They are written as body wrenches into xfrc_applied, which MuJoCo applies in the same
 * mj_forward after mj_passive: the pivot force sensor, which subtracts xfrc_applied from the
 * object's Newton-Euler balance, then reports the true grasp reaction. (qfrc_passive would be the
 * usual target, but it bypasses cfrc_ext and the force sensor would miss these forces.)
 *
 * Sensors (<sensor><plugin instance=.../>; stage: velocity), in declaration order:
 *  0: the RCC force on the object at grasp point 2, inertial frame: fx, fy, nz (= 0) [N, N, N m];
 *  1: diagnostics: RCC deflection x, y [m], its rate x, y [m/s], wall penetration [m] (>= 0),
 *     wall force x on the object [N], base disturbance on, arm disturbance on [0/1].
 * Plugin state (4 numbers, reset to "off"): base on, arm on, base since [s], arm since [s] (-1: off).
 *
 * Start-up may allocate (init, copy); compute and advance do not. */
#include <mujoco/mujoco.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char* const kAttributes[] = {
    "rcc_site",       "grasp_site",        "object_body",       "rcc_body",
    "base_body",      "trigger_joint",     "base_dist_site",    "arm_dist_site",
    "arm_dist_body",  "rcc_stiffness",     "rcc_damping",       "wall_x",
    "wall_stiffness", "base_dist_enabled", "base_dist_force",   "base_dist_torque",
    "base_dist_trigger_x", "arm_dist_enabled", "arm_dist_force", "arm_dist_trigger_x",
    "wall_site",      "wall_extra_sites",  "wall_extra_radii",
};
#define N_ATTR ((int)(sizeof(kAttributes) / sizeof(kAttributes[0])))

enum { kStateBaseOn = 0, kStateArmOn, kStateBaseSince, kStateArmSince, kStateCount };
enum { kSensorRcc = 3, kSensorDiag = 8, kMaxExtra = 64 };

typedef struct {
  int has_rcc;
  int s_rcc, s_g2, s_wall, b_obj, b_arm, b_base, b_root, j_trig, s_bdist, s_adist, b_adist;
  double kx, ky, bx, by, xw, kw;
  int db_on, da_on;
  double dbx, dby, dbn, db_trig, dax, day, da_trig;
  int n_extra;                                   /* wall_extra_sites: count, sites, their bodies */
  int s_extra[kMaxExtra], b_extra[kMaxExtra];
  double r_extra[kMaxExtra];
} Forces;

static void warn(const char* what, const char* key, const char* value) {
  mju_warning("mic.forces: config %s '%s': %s", key, value ? value : "(missing)", what);
}

static int id_of(const mjModel* m, int instance, int type, const char* key) {
  const char* v = mj_getPluginConfig(m, instance, key);
  const int id = v ? mj_name2id(m, type, v) : -1;
  if (id < 0) warn("no such element in the model", key, v);
  return id;
}

/* Parse n doubles from config `key`; 0 on success. */
static int numbers(const mjModel* m, int instance, const char* key, double* out, int n) {
  const char* v = mj_getPluginConfig(m, instance, key);
  if (!v) {
    warn("missing", key, v);
    return -1;
  }
  const char* p = v;
  for (int i = 0; i < n; ++i) {
    char* end = NULL;
    out[i] = strtod(p, &end);
    if (end == p) {
      warn("expected numbers", key, v);
      return -1;
    }
    p = end;
  }
  while (*p == ' ') ++p;
  if (*p != '\0') {
    warn("too many values", key, v);
    return -1;
  }
  return 0;
}

/* The config `key` is present and empty: an element the model does not have. */
static int empty(const mjModel* m, int instance, const char* key) {
  const char* v = mj_getPluginConfig(m, instance, key);
  return v != NULL && v[0] == '\0';
}

/* The optional wall_extra_sites (site names, space-separated) and wall_extra_radii (one each). */
static int parse_extra(const mjModel* m, int instance, Forces* f) {
  f->n_extra = 0;
  const char* names = mj_getPluginConfig(m, instance, "wall_extra_sites");
  if (!names || !names[0]) return 0;
  char buf[4096];
  if (strlen(names) >= sizeof buf) {
    warn("too long", "wall_extra_sites", names);
    return -1;
  }
  strcpy(buf, names);
  for (char* tok = strtok(buf, " "); tok; tok = strtok(NULL, " ")) {
    if (f->n_extra == kMaxExtra) {
      warn("more than 64 sites", "wall_extra_sites", names);
      return -1;
    }
    const int id = mj_name2id(m, mjOBJ_SITE, tok);
    if (id < 0) {
      warn("no such site in the model", "wall_extra_sites", tok);
      return -1;
    }
    f->s_extra[f->n_extra] = id;
    f->b_extra[f->n_extra] = m->site_bodyid[id];
    ++f->n_extra;
  }
  return numbers(m, instance, "wall_extra_radii", f->r_extra, f->n_extra);
}

static int parse(const mjModel* m, int instance, Forces* f) {
  int bad = 0;
  const int no_rcc = empty(m, instance, "rcc_site");
  if (no_rcc != empty(m, instance, "rcc_body")) {
    warn("rcc_site and rcc_body must both be set or both be empty", "rcc_body", mj_getPluginConfig(m, instance, "rcc_body"));
    return -1;
  }
  f->has_rcc = !no_rcc;
  f->s_rcc = f->has_rcc ? id_of(m, instance, mjOBJ_SITE, "rcc_site") : -1;
  f->s_g2 = id_of(m, instance, mjOBJ_SITE, "grasp_site");
  f->s_wall = id_of(m, instance, mjOBJ_SITE, "wall_site");
  f->b_obj = id_of(m, instance, mjOBJ_BODY, "object_body");
  f->b_arm = f->has_rcc ? id_of(m, instance, mjOBJ_BODY, "rcc_body") : -1;
  f->b_base = id_of(m, instance, mjOBJ_BODY, "base_body");
  f->j_trig = id_of(m, instance, mjOBJ_JOINT, "trigger_joint");
  f->s_bdist = id_of(m, instance, mjOBJ_SITE, "base_dist_site");
  f->s_adist = id_of(m, instance, mjOBJ_SITE, "arm_dist_site");
  f->b_adist = id_of(m, instance, mjOBJ_BODY, "arm_dist_body");
  bad |= (f->has_rcc && (f->s_rcc < 0 || f->b_arm < 0)) || f->s_g2 < 0 || f->s_wall < 0 || f->b_obj < 0 || f->b_base < 0 ||
         f->j_trig < 0 || f->s_bdist < 0 || f->s_adist < 0 || f->b_adist < 0;
  if (!bad) f->b_root = m->body_rootid[f->b_base];
  double k[2], b[2], x[1], fb[2], tb[1], tr[1], fa[2], ta[1], eb[1], ea[1];
  bad |= numbers(m, instance, "rcc_stiffness", k, 2) | numbers(m, instance, "rcc_damping", b, 2);
  bad |= numbers(m, instance, "wall_x", x, 1);
  double kw[1];
  bad |= numbers(m, instance, "wall_stiffness", kw, 1);
  bad |= numbers(m, instance, "base_dist_enabled", eb, 1) | numbers(m, instance, "base_dist_force", fb, 2);
  bad |= numbers(m, instance, "base_dist_torque", tb, 1) | numbers(m, instance, "base_dist_trigger_x", tr, 1);
  bad |= numbers(m, instance, "arm_dist_enabled", ea, 1) | numbers(m, instance, "arm_dist_force", fa, 2);
  bad |= numbers(m, instance, "arm_dist_trigger_x", ta, 1);
  if (bad) return -1;
  f->kx = k[0];
  f->ky = k[1];
  f->bx = b[0];
  f->by = b[1];
  f->xw = x[0];
  f->kw = kw[0];
  f->db_on = eb[0] != 0.0;
  f->dbx = fb[0];
  f->dby = fb[1];
  f->dbn = tb[0];
  f->db_trig = tr[0];
  f->da_on = ea[0] != 0.0;
  f->dax = fa[0];
  f->day = fa[1];
  f->da_trig = ta[0];
  return parse_extra(m, instance, f);
}

/* The RCC and wall state at the current positions and velocities (needs site_xpos, site_xmat,
 * subtree_com, cvel: position and velocity stages). out: dx dy vx vy fx fy pen fw. */
static void rcc_wall(const Forces* f, const mjData* d, double* out) {
  const mjtNum* sx = d->site_xpos;
  if (!f->has_rcc) {
    const double pen = sx[3 * f->s_wall] - f->xw;
    for (int k = 0; k < 6; ++k) out[k] = 0.0;
    out[6] = pen > 0.0 ? pen : 0.0;
    out[7] = pen > 0.0 ? -f->kw * pen : 0.0;
    return;
  }
  const mjtNum* cv = d->cvel;
  const double pcx = sx[3 * f->s_rcc], pcy = sx[3 * f->s_rcc + 1];
  const double pgx = sx[3 * f->s_g2], pgy = sx[3 * f->s_g2 + 1];
  const double cx = d->subtree_com[3 * f->b_root], cy = d->subtree_com[3 * f->b_root + 1];
  /* point velocities from the com-based spatial velocities: v(p) = v + w x (p - c0) */
  const mjtNum* va = cv + 6 * f->b_arm;
  const mjtNum* vb = cv + 6 * f->b_obj;
  const double vx = (vb[3] - vb[2] * (pgy - cy)) - (va[3] - va[2] * (pcy - cy));
  const double vy = (vb[4] + vb[2] * (pgx - cx)) - (va[4] + va[2] * (pcx - cx));
  const double dx = pgx - pcx, dy = pgy - pcy;
  /* RCC axes: arm 2's last-link frame (site frame of the RCC centre; xmat row-major) */
  const double co = d->site_xmat[9 * f->s_rcc], si = d->site_xmat[9 * f->s_rcc + 3];
  const double flx = -(f->kx * (co * dx + si * dy) + f->bx * (co * vx + si * vy));
  const double fly = -(f->ky * (-si * dx + co * dy) + f->by * (-si * vx + co * vy));
  const double pen = sx[3 * f->s_wall] - f->xw;
  out[0] = dx;
  out[1] = dy;
  out[2] = vx;
  out[3] = vy;
  out[4] = co * flx - si * fly;
  out[5] = si * flx + co * fly;
  out[6] = pen > 0.0 ? pen : 0.0;
  out[7] = pen > 0.0 ? -f->kw * pen : 0.0;
}

static void passive(const Forces* f, const mjData* d, const mjtNum* state) {
  /* the bodies of the extra wall sites: cleared first, then the rows below assign theirs, then
   * each extra contact adds (a body may carry several contact points, or be one assigned below) */
  for (int i = 0; i < f->n_extra; ++i) {
    mjtNum* x = d->xfrc_applied + 6 * f->b_extra[i];
    x[0] = x[1] = x[5] = 0.0;
  }
  double s[8];
  rcc_wall(f, d, s);
  const double fx = s[4], fy = s[5], fw = s[7];
  const mjtNum* sx = d->site_xpos;
  const mjtNum* xi = d->xipos;
  mjtNum* xf = d->xfrc_applied;
  const double pgx = sx[3 * f->s_g2], pgy = sx[3 * f->s_g2 + 1];
  const double ox = xi[3 * f->b_obj], oy = xi[3 * f->b_obj + 1];
  const double ax = f->has_rcc ? xi[3 * f->b_arm] : 0.0, ay = f->has_rcc ? xi[3 * f->b_arm + 1] : 0.0;
  /* wrenches about each body's CM (world axes): rows of xfrc_applied [f; torque]; the RCC acts
   * at grasp point 2, the wall (x only) at the wall site. With the wall at grasp point 2 the two
   * x forces share one lever, summed first (the same rounding as before wall_site existed). */
  const int wall_at_g2 = f->s_wall == f->s_g2;
  const double fox = fx + fw;
  mjtNum* xo = xf + 6 * f->b_obj;
  xo[0] = fox;
  xo[1] = fy;
  xo[5] = wall_at_g2 ? (pgx - ox) * fy - (pgy - oy) * fox
                     : (pgx - ox) * fy - (pgy - oy) * fx - (sx[3 * f->s_wall + 1] - oy) * fw;
  const int adist_is_arm = f->has_rcc && f->b_adist == f->b_arm;
  double arm0 = -fx, arm1 = -fy, arm2 = -((pgx - ax) * fy - (pgy - ay) * fx);
  mjtNum* xb = xf + 6 * f->b_base;
  if (state[kStateBaseOn] != 0.0) {
    const double px = sx[3 * f->s_bdist], py = sx[3 * f->s_bdist + 1];
    const double bx0 = xi[3 * f->b_base], by0 = xi[3 * f->b_base + 1];
    xb[0] = f->dbx;
    xb[1] = f->dby;
    xb[5] = f->dbn + (px - bx0) * f->dby - (py - by0) * f->dbx;
  } else {
    xb[0] = xb[1] = xb[5] = 0.0;
  }
  mjtNum* xa = xf + 6 * f->b_adist;
  if (state[kStateArmOn] != 0.0) {
    const double px = sx[3 * f->s_adist], py = sx[3 * f->s_adist + 1];
    const double qx = xi[3 * f->b_adist], qy = xi[3 * f->b_adist + 1];
    const double tz = (px - qx) * f->day - (py - qy) * f->dax;
    if (adist_is_arm) {
      arm0 = arm0 + f->dax;
      arm1 = arm1 + f->day;
      arm2 = arm2 + tz;
    } else {
      xa[0] = f->dax;
      xa[1] = f->day;
      xa[5] = tz;
    }
  } else if (!adist_is_arm) {
    xa[0] = xa[1] = xa[5] = 0.0;
  }
  if (f->has_rcc) {
    mjtNum* xr = xf + 6 * f->b_arm;
    xr[0] = arm0;
    xr[1] = arm1;
    xr[5] = arm2;
  }
  for (int i = 0; i < f->n_extra; ++i) {
    const double px = sx[3 * f->s_extra[i]] + f->r_extra[i], py = sx[3 * f->s_extra[i] + 1];
    const double pen = px - f->xw;
    if (pen <= 0.0) continue;
    const double fe = -f->kw * pen;
    const int b = f->b_extra[i];
    mjtNum* x = xf + 6 * b;
    x[0] += fe;
    x[5] += -(py - xi[3 * b + 1]) * fe;   /* about the body's CM: (p - c) x (fe, 0) */
  }
}

/* ------------------------------------------------------------------ plugin callbacks */

static int nstate(const mjModel* m, int instance) {
  (void)m;
  (void)instance;
  return kStateCount;
}

static int nsensordata(const mjModel* m, int instance, int sensor_id) {
  int order = 0;
  for (int i = 0; i < sensor_id; ++i) order += m->sensor_plugin[i] == instance;
  return order == 0 ? kSensorRcc : kSensorDiag;
}

static int init(const mjModel* m, mjData* d, int instance) {
  Forces* f = (Forces*)malloc(sizeof(Forces));
  if (!f) return -1;
  if (parse(m, instance, f) != 0) {
    free(f);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)f;
  return 0;
}

static void destroy(mjData* d, int instance) {
  free((void*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  Forces* f = (Forces*)malloc(sizeof(Forces));
  if (f) memcpy(f, (const void*)src->plugin_data[instance], sizeof(Forces));
  dest->plugin_data[instance] = (uintptr_t)f;
}

static void reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  (void)m;
  (void)data;
  (void)instance;
  state[kStateBaseOn] = state[kStateArmOn] = 0.0;
  state[kStateBaseSince] = state[kStateArmSince] = -1.0;
}

static void compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  const Forces* f = (const Forces*)d->plugin_data[instance];
  const mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  if (capability_bit & mjPLUGIN_PASSIVE) passive(f, d, state);
  if (capability_bit & mjPLUGIN_SENSOR) {
    double s[8];
    rcc_wall(f, d, s);
    int order = 0;
    for (int i = 0; i < m->nsensor; ++i) {
      if (m->sensor_plugin[i] != instance) continue;
      mjtNum* out = d->sensordata + m->sensor_adr[i];
      if (order++ == 0) {
        out[0] = s[4];
        out[1] = s[5];
        out[2] = 0.0;
      } else {
        for (int k = 0; k < 4; ++k) out[k] = s[k];
        out[4] = s[6];
        out[5] = s[7];
        out[6] = state[kStateBaseOn];
        out[7] = state[kStateArmOn];
      }
    }
  }
}

/* End of a physics step: latch the disturbances whose trigger the base has reached. */
static void advance(const mjModel* m, mjData* d, int instance) {
  const Forces* f = (const Forces*)d->plugin_data[instance];
  mjtNum* state = d->plugin_state + m->plugin_stateadr[instance];
  const double x0 = d->qpos[m->jnt_qposadr[f->j_trig]];
  if (f->db_on && state[kStateBaseOn] == 0.0 && x0 >= f->db_trig) {
    state[kStateBaseOn] = 1.0;
    state[kStateBaseSince] = d->time;
  }
  if (f->da_on && state[kStateArmOn] == 0.0 && x0 >= f->da_trig) {
    state[kStateArmOn] = 1.0;
    state[kStateArmSince] = d->time;
  }
}

mjPLUGIN_LIB_INIT(mic_forces) {
  mjpPlugin p;
  mjp_defaultPlugin(&p);
  p.name = "mic.forces";
  p.capabilityflags = mjPLUGIN_PASSIVE | mjPLUGIN_SENSOR;
  p.needstage = mjSTAGE_VEL;
  p.nattribute = N_ATTR;
  p.attributes = kAttributes;
  p.nstate = nstate;
  p.nsensordata = nsensordata;
  p.init = init;
  p.destroy = destroy;
  p.copy = copy;
  p.reset = reset;
  p.compute = compute;
  p.advance = advance;
  mjp_registerPlugin(&p);
}
