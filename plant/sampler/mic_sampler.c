/* The plant's sensor model: see mic_sampler.h. */
#include "mic_sampler.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define PCG_MULT 6364136223846793005ULL
#define PCG_INC 0xda3e39cb94b95bdbULL /* odd: the stream */

static uint32_t pcg32(uint64_t* state) {
  const uint64_t old = *state;
  *state = old * PCG_MULT + PCG_INC;
  const uint32_t xorshifted = (uint32_t)(((old >> 18u) ^ old) >> 27u);
  const uint32_t rot = (uint32_t)(old >> 59u);
  return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
}

/* uniform in (0, 1): 53 random bits, never 0 (log below) */
static double uniform(uint64_t* state) {
  const uint64_t hi = pcg32(state), lo = pcg32(state);
  const uint64_t bits = ((hi << 32) | lo) >> 11;
  return ((double)bits + 0.5) * (1.0 / 9007199254740992.0);
}

int mic_sampler_size(void) { return (int)sizeof(mic_sampler); }

void mic_sampler_reseed(mic_sampler* s) {
  s->state = 0;
  (void)pcg32(&s->state);
  s->state += s->seed;
  (void)pcg32(&s->state);
  s->have_spare = 0;
  s->spare = 0.0;
}

double mic_sampler_normal(mic_sampler* s) {
  if (s->have_spare) {
    s->have_spare = 0;
    return s->spare;
  }
  const double u1 = uniform(&s->state), u2 = uniform(&s->state);
  const double r = sqrt(-2.0 * log(u1));
  const double a = 6.283185307179586 * u2;
  s->spare = r * sin(a);
  s->have_spare = 1;
  return r * cos(a);
}

/* Component `name` of sensor i's '+'-separated name: its index, or -1. */
static int component_of(const char* sensor_name, const char* name) {
  const size_t len = strlen(name);
  int comp = 0;
  const char* p = sensor_name;
  for (;;) {
    const char* e = strchr(p, '+');
    const size_t n = e ? (size_t)(e - p) : strlen(p);
    if (n == len && strncmp(p, name, len) == 0) return comp;
    if (!e) return -1;
    p = e + 1;
    ++comp;
  }
}

static int find(const mjModel* m, const char* name, int* sensor, int* comp) {
  for (int i = 0; i < m->nsensor; ++i) {
    const char* sn = mj_id2name(m, mjOBJ_SENSOR, i);
    if (!sn) continue;
    const int c = component_of(sn, name);
    if (c >= 0 && c < m->sensor_dim[i]) {
      *sensor = i;
      *comp = c;
      return 0;
    }
  }
  return -1;
}

int mic_sensor_component(const mjModel* m, const char* name, int* adr) {
  int i, c;
  if (find(m, name, &i, &c) != 0) return -1;
  *adr = m->sensor_adr[i] + c;
  return 0;
}

int mic_sampler_init(mic_sampler* s, const mjModel* m, const char* const* names, int n, uint64_t seed,
                     char* err, int errlen) {
  memset(s, 0, sizeof *s);
  if (n < 0 || n > MIC_SAMPLER_MAX_SIGNALS) {
    snprintf(err, (size_t)errlen, "%d signals requested, at most %d", n, MIC_SAMPLER_MAX_SIGNALS);
    return -1;
  }
  for (int k = 0; k < n; ++k) {
    int i, c;
    if (find(m, names[k], &i, &c) != 0) {
      snprintf(err, (size_t)errlen, "signal %s: no sensor of the model is named after it", names[k]);
      return -1;
    }
    if (3 * (c + 1) > m->nuser_sensor) {
      snprintf(err, (size_t)errlen, "signal %s: sensor %s has no (bias, std, quantum) user data "
               "(nuser_sensor %d)", names[k], mj_id2name(m, mjOBJ_SENSOR, i), (int)m->nuser_sensor);
      return -1;
    }
    const mjtNum* u = m->sensor_user + (size_t)i * (size_t)m->nuser_sensor + 3 * c;
    s->bias[k] = u[0];
    s->std[k] = u[1];
    s->quantum[k] = u[2];
    s->comp[k] = c;
    s->adr[k] = m->sensor_adr[i] + c;
    const int t = m->sensor_type[i];
    if (t == mjSENS_FORCE || t == mjSENS_TORQUE) {
      s->vec[k] = m->sensor_adr[i];
      s->site[k] = m->sensor_objid[i];
    } else {
      s->vec[k] = -1;
      s->site[k] = -1;
    }
  }
  s->n = n;
  s->seed = seed;
  mic_sampler_reseed(s);
  return 0;
}

void mic_sampler_truth(const mic_sampler* s, const mjModel* m, const mjData* d, double* out) {
  (void)m;
  for (int k = 0; k < s->n; ++k) {
    if (s->vec[k] < 0) {
      out[k] = d->sensordata[s->adr[k]];
    } else {
      const mjtNum* v = d->sensordata + s->vec[k];
      const mjtNum* R = d->site_xmat + 9 * s->site[k] + 3 * s->comp[k];
      out[k] = R[0] * v[0] + R[1] * v[1] + R[2] * v[2];
    }
  }
}

void mic_sampler_sample(mic_sampler* s, const mjModel* m, const mjData* d, double* out) {
  mic_sampler_truth(s, m, d, out);
  for (int k = 0; k < s->n; ++k) {
    const double v = out[k] + s->bias[k] + s->std[k] * mic_sampler_normal(s);
    const double q = s->quantum[k];
    out[k] = q > 0.0 ? nearbyint(v / q) * q : v;
  }
}

void mic_momentum_of(const mjModel* m, const mjData* d, double ls, mic_momentum* out) {
  const int root = m->body_rootid[1];
  const double c0x = d->subtree_com[3 * root], c0y = d->subtree_com[3 * root + 1];
  double px = 0, py = 0, l = 0, e = 0, mt = 0, mx = 0, my = 0;
  for (int b = 1; b < m->nbody; ++b) {
    const mjtNum* cv = d->cvel + 6 * b;
    const mjtNum* xi = d->xipos + 3 * b;
    const double w = cv[2];
    /* the body CM's velocity: cvel is about the subtree CM of the root, v(p) = v + w x (p - c0) */
    const double vx = cv[3] - w * (xi[1] - c0y), vy = cv[4] + w * (xi[0] - c0x);
    const double mb = m->body_mass[b], izz = m->body_inertia[3 * b + 2];
    px += mb * vx;
    py += mb * vy;
    l += mb * (xi[0] * vy - xi[1] * vx) + izz * w;
    e += 0.5 * (mb * (vx * vx + vy * vy) + izz * w * w);
    mt += mb;
    mx += mb * xi[0];
    my += mb * xi[1];
  }
  out->mass = mt;
  out->cm[0] = mx / mt;
  out->cm[1] = my / mt;
  out->p[0] = px;
  out->p[1] = py;
  out->l_origin = l + ls;
  out->l_cm = l - (out->cm[0] * py - out->cm[1] * px) + ls;
  out->kinetic_energy = e;
}
