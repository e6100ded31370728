/* mic_sampler: the plant's sensor model, shared by the native plant node and the Python reference
 * plant (through ctypes), so both produce the same numbers from the same state and seed.
 *
 * The model's sensors are named after the bus signals they fill (mic_sffr/plant/model.py writes them):
 * a sensor's name lists its components' signal names joined by '+', "_" for a component that
 * fills none (e.g. "ObjX_m+ObjY_m+_" for a framepos). mic_sampler_init() finds each requested
 * signal by name, so no index plan exists anywhere else. Per component the sensor's `user` data
 * holds (bias, noise std, quantum) in groups of three (nuser_sensor = 3 x components, at most 9).
 * force and torque sensors (site frame in MuJoCo) are rotated into the inertial frame with their
 * site's orientation.
 *
 * Noise: value = quantise(true + bias + std * z), z standard normal, one z per signal per sample
 * in request order, from PCG32 (O'Neill's PCG-XSH-RR 64/32, stream 0xda3e39cb94b95bdb) seeded with
 * the scenario's seed, turned into normals by the Box-Muller transform (pairs, the second of a pair
 * used next): portable integer arithmetic plus libm's log, sqrt, cos, sin. Quantise: q > 0:
 * nearbyint(v / q) * q (round half to even), q = 0: v.
 *
 * Fixed-size, no heap: everything lives in the caller's mic_sampler (start-up may fail, with a
 * message naming the signal; sampling cannot fail). */
#ifndef MIC_SAMPLER_H_
#define MIC_SAMPLER_H_

#include <mujoco/mujoco.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MIC_SAMPLER_MAX_SIGNALS 64

typedef struct {
  int n;
  int adr[MIC_SAMPLER_MAX_SIGNALS];       /* sensordata index of the component (not rotated) */
  int vec[MIC_SAMPLER_MAX_SIGNALS];       /* rotated: sensordata index of the 3-vector; -1 otherwise */
  int site[MIC_SAMPLER_MAX_SIGNALS];      /* rotated: the site whose orientation rotates it */
  int comp[MIC_SAMPLER_MAX_SIGNALS];      /* component 0..2 */
  double bias[MIC_SAMPLER_MAX_SIGNALS];
  double std[MIC_SAMPLER_MAX_SIGNALS];
  double quantum[MIC_SAMPLER_MAX_SIGNALS];
  uint64_t seed;
  uint64_t state;
  int have_spare;
  double spare;
} mic_sampler;

/* sizeof(mic_sampler), for ctypes callers. */
int mic_sampler_size(void);

/* Find the n signals `names` among the model's sensors and seed the generator. 0 on success; -1
 * with a message in err (naming the signal) otherwise. */
int mic_sampler_init(mic_sampler* s, const mjModel* m, const char* const* names, int n, uint64_t seed,
                     char* err, int errlen);

/* Back to the first number of the seed's stream. */
void mic_sampler_reseed(mic_sampler* s);

/* The true values of the signals at d (after mj_forward), in request order. */
void mic_sampler_truth(const mic_sampler* s, const mjModel* m, const mjData* d, double* out);

/* One sample: truth + bias + std * z, quantised; draws n normals. */
void mic_sampler_sample(mic_sampler* s, const mjModel* m, const mjData* d, double* out);

/* The next standard normal of the generator (tests). */
double mic_sampler_normal(mic_sampler* s);

/* Address and size of a named sensor component ("ObjX_m"): sensordata index into *adr, returns 0,
 * or -1 when no sensor lists the name. Rotation is not applied (for diagnostics sensors). */
int mic_sensor_component(const mjModel* m, const char* name, int* adr);

/* The system's momentum and energy, body by body (bodies 1..nbody-1) from MuJoCo's com-based
 * spatial velocities (needs subtree_com, xipos and cvel: mj_forward's position and velocity
 * stages): the one definition of the plant's ground truth, for the native node and the Python
 * reference plant. ls: the object's internal angular momentum L_s (a constant in plane motion,
 * not a mass property), added to both angular momenta. In the plane (z up). */
typedef struct {
  double mass;             /* total [kg] */
  double cm[2];            /* system CM [m] */
  double p[2];             /* linear momentum [N s] */
  double l_origin;         /* angular momentum about the inertial origin [N m s] */
  double l_cm;             /* angular momentum about the system CM [N m s] */
  double kinetic_energy;   /* [J] */
} mic_momentum;

void mic_momentum_of(const mjModel* m, const mjData* d, double ls, mic_momentum* out);

#ifdef __cplusplus
}
#endif
#endif
