/* mfm.h: the C API of mfm (C99; usable from C++, JNI, Swift, Rust and anything with a C FFI).
 *
 * A positioner over a magnetic map: the same one `mfm_locate` runs (match/mfm_run.hpp's
 * Positioner over the core Locator, or a bank of hypotheses where the start is uncertain), fed
 * sample by sample as a phone delivers them, its output epochs read back as they come.
 *
 *   mfm_map* map = NULL;
 *   if (mfm_map_open_file("floor0_map.json", &map) != MFM_OK) { puts(mfm_last_error()); ... }
 *   mfm_options opt; mfm_options_default(&opt);
 *   mfm_start start; mfm_start_default(&start);
 *   start.position = MFM_POSITION_GIVEN; start.x_m = 12.5; start.y_m = 3.0; start.sigma_m = 1.0;
 *   start.heading = MFM_HEADING_COMPASS; start.heading_rad = yaw_from_rotation_vector;
 *   mfm_locator* loc = NULL;
 *   mfm_locator_create(map, &opt, &start, &loc);
 *   ... per sensor event: mfm_push_acc / mfm_push_gyro / mfm_push_mag / mfm_push_wifi ...
 *   mfm_epoch e; while (mfm_pop_epoch(loc, &e) == 1) draw(e.x_m, e.y_m, e.sigma_m);
 *   mfm_locator_destroy(loc); mfm_map_close(map);
 *
 * Conventions (docs/formats.md): the navigation frame n is local ENU (x east, y north, z up, metres,
 * the map's own origin); the body frame b is the phone's (Android's sensor axes: x right, y up the
 * screen, z out of it); times are seconds on one clock common to all streams, increasing per
 * stream; accelerometer specific force in m/s^2 (gravity included, ~ +9.8 on z lying flat),
 * gyroscope rad/s, magnetometer micro-tesla *uncalibrated or calibrated, but always the same*
 * (the profile is bias-free, Eq. 19), heading is the device heading as ENU yaw in radians
 * (counter-clockwise from east; frames.hpp device_heading: the yaw of the phone's y - z axis;
 * docs/sdk.md gives it from Android's rotation vector).
 *
 * Enumerations travel as int fields (a fixed size across compilers and FFIs); a value outside its
 * enumeration is refused with MFM_ERROR_ARGUMENT.
 *
 * Errors: every function returns an mfm_status, except mfm_pop_epoch and mfm_map_field (1 / 0 /
 * a negative mfm_status), the version queries and the releases (which cannot fail);
 * mfm_last_error() gives a one-line message of the calling thread's last failure. No C++
 * exception ever crosses this boundary.
 *
 * Threads: a locator is not thread-safe (one thread pushes and pops it); different locators may
 * run on different threads. A map is read-only once opened and may be shared by any number of
 * locators on any threads; closing it while locators use it is safe (they hold it). The candidate
 * search of a locator runs on `mfm_options.threads` worker threads of its own.
 *
 * Memory: the locator allocates at create (a few MB with a bank of hypotheses) and not per sample.
 */
#ifndef MFM_MFM_H
#define MFM_MFM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Version of this header's API (incremented on any incompatible change). */
#define MFM_API_VERSION 1

typedef enum mfm_status {
  MFM_OK = 0,
  MFM_ERROR_ARGUMENT = 1, /**< a null pointer, NaN, inf or a value out of its range */
  MFM_ERROR_IO = 2,       /**< a file could not be read */
  MFM_ERROR_FORMAT = 3,   /**< not a valid map (mfm_last_error names the field and line) */
  MFM_ERROR_SAMPLE = 4,   /**< a sample refused: not finite, not after the stream's previous one, or out of physical range */
  MFM_ERROR_MEMORY = 5,   /**< out of memory */
  MFM_ERROR_INTERNAL = 6  /**< a bug: please report it with mfm_last_error()'s text */
} mfm_status;

/** The paper's four modes (Section VI-C): PDR alone, MFM alone, MFM/PDR with a fixed noise, and
 *  MFM/PDR with the adaptive noise of Eqs. 23-29 (the default). */
typedef enum mfm_mode { MFM_MODE_PDR = 0, MFM_MODE_MFM = 1, MFM_MODE_MFM_PDR = 2, MFM_MODE_AMFM_PDR = 3 } mfm_mode;

typedef struct mfm_options {
  int mode;               /**< an mfm_mode; default MFM_MODE_AMFM_PDR */
  /** 0 (default): auto, as mfm_locate (a known heading: one Locator; a compass or no heading:
   *  the particle filter around the start, which then tracks); 1: one Locator; 2 .. 24: a bank of
   *  that many start headings. A start sigma of 2 m or more, or an unknown position, always runs
   *  the particle filter. */
  int hypotheses;
  int threads;            /**< threads of the candidate search, the caller's included (0 .. 64); 0: the machine's; 1: the caller's only */
  double output_rate_hz;  /**< rate of the output epochs (default 10; at most the IMU's rate in effect) */
} mfm_options;

typedef enum mfm_position_kind {
  MFM_POSITION_GIVEN = 0,   /**< x_m, y_m with sigma_m (from a sigma of 2 m on, a bank seeds around it) */
  MFM_POSITION_UNKNOWN = 1, /**< anywhere on the map (the whole-floor start); x_m, y_m, sigma_m unused; Wi-Fi scans weigh the hypotheses */
  MFM_POSITION_WIFI = 2     /**< x_m, y_m, sigma_m from mfm_map_wifi_fix (mfm_locate's Wi-Fi start): later scans weigh the hypotheses */
} mfm_position_kind;

typedef enum mfm_heading_kind {
  MFM_HEADING_NONE = 0,    /**< no heading: a bank finds it (heading_rad unused) */
  MFM_HEADING_COMPASS = 1, /**< the phone's own heading (e.g. Android's rotation vector): a weak prior, a bank of headings about it */
  MFM_HEADING_KNOWN = 2    /**< a heading the caller trusts to heading_sigma_rad: one Locator (the paper's start) */
} mfm_heading_kind;

typedef struct mfm_start {
  double t_s;                /**< start of the output (the position holds then); NaN: the first epoch after alignment */
  int position;              /**< an mfm_position_kind */
  double x_m, y_m;           /**< x east, y north, in the map's frame [m] */
  double sigma_m;            /**< standard deviation of the position [m], >= 0 */
  int heading;               /**< an mfm_heading_kind */
  double heading_rad;        /**< device heading, ENU yaw [rad] */
  double heading_sigma_rad;  /**< its standard deviation (>= 0); 0: the default, 5 deg for KNOWN, 20 deg for COMPASS */
} mfm_start;

/** What the matching says of an epoch (the core's MatchState). */
typedef enum mfm_match_state {
  MFM_MATCH_NONE = 0,      /**< no matching (PDR mode) */
  MFM_MATCH_WAITING = 1,   /**< no fix yet */
  MFM_MATCH_COASTING = 2,  /**< on the PDR since the last fix */
  MFM_MATCH_MATCHED = 3,   /**< a fix was used at this epoch */
  MFM_MATCH_PENDING = 4,   /**< a match held back until a chain confirms it */
  MFM_MATCH_REJECTED = 5,  /**< a match refused (gate or window edge) */
  MFM_MATCH_OFF_MAP = 6,   /**< every candidate left the valid map */
  MFM_MATCH_FLAT = 7,      /**< the map's gradients do not fix the position here */
  MFM_MATCH_FAILED = 8,    /**< the profile or the update refused the input */
  MFM_MATCH_MAG_FAULT = 9  /**< matching off: the magnetometer is implausible (dead, stuck, other units) */
} mfm_match_state;

typedef enum mfm_motion { MFM_MOTION_ALIGNING = 0, MFM_MOTION_STILL = 1, MFM_MOTION_WALKING = 2, MFM_MOTION_MOVING = 3 } mfm_motion;

/** One output epoch. */
typedef struct mfm_epoch {
  double t_s;
  double x_m, y_m, z_m;        /**< position in the map's frame [m] (z: relative to the start) */
  double P_xy_m2[4];           /**< horizontal covariance, row-major (xx, xy, yx, yy) [m^2]; covers the hypotheses' spread */
  double sigma_m;              /**< sqrt of P_xy's largest eigenvalue [m] */
  double heading_rad;          /**< device heading, ENU yaw [rad] (NaN where undefined) */
  double heading_sigma_rad;
  double step_scale;           /**< the filter's step-length scale (1: the step model as is) */
  double C_b_n[9];             /**< attitude, body to n, row-major */
  double match_score;          /**< DTW cost of the latest match [uT^2] (NaN before one) */
  double walked_m;             /**< walking since the start [m] */
  int floor;                   /**< the map's floor (a map holds one floor today; 0 without a map) */
  int motion;                  /**< an mfm_motion */
  int match;                   /**< an mfm_match_state */
  int hypotheses;              /**< live hypotheses (0: one Locator, or a seeded bank's scout before its seeds exist) */
  int clusters;                /**< groups of them within the bank's cluster radius */
  double best_weight;          /**< the best hypothesis's share of the weight */
  double ess;                  /**< effective number of hypotheses */
  int converged;               /**< 1: the bank has converged; with one Locator (or a scout): a fix has been used */
} mfm_epoch;

/** One access point of a Wi-Fi scan. */
typedef struct mfm_wifi_reading {
  uint64_t bssid;   /**< the MAC address, 48 bits (0x202300000001 for 20:23:00:00:00:01) */
  double rss_dBm;
} mfm_wifi_reading;

typedef struct mfm_map mfm_map;
typedef struct mfm_locator mfm_locator;

/* ---- library ---- */
/** "0.1.0". */
const char* mfm_version(void);
/** MFM_API_VERSION of the library actually linked. */
int mfm_api_version(void);
/** The calling thread's last error message ("" if none); valid until its next failing call. */
const char* mfm_last_error(void);

/* ---- maps ---- */
/** Reads a map file (docs/formats.md). */
mfm_status mfm_map_open_file(const char* path, mfm_map** out);
/** Reads a map from memory (the bytes of an uncompressed map file; `label` names it in errors, may be NULL). */
mfm_status mfm_map_open_buffer(const void* data, size_t size, const char* label, mfm_map** out);
/** Releases the caller's reference (locators made from it keep theirs). NULL is allowed. */
void mfm_map_close(mfm_map* map);
/** The grid: origin (centre of cell 0, 0), cell side and size. Any out pointer may be NULL. */
mfm_status mfm_map_geometry(const mfm_map* map, double* x0_m, double* y0_m, double* cell_m, int* nx, int* ny);
/** The field in the map at (x, y), n frame [uT], bilinear (the core's lookup): 1, or 0 (B zero)
 *  outside the valid cells, or -MFM_ERROR_ARGUMENT for a NULL argument. */
int mfm_map_field(const mfm_map* map, double x_m, double y_m, double B_n_uT[3]);
/** A coarse position from one Wi-Fi scan against the map's fingerprints (mfm_map build from
 *  survey scans). MFM_ERROR_ARGUMENT when the map has none or the scan shares too few access
 *  points with them (mfm_last_error says which). */
mfm_status mfm_map_wifi_fix(const mfm_map* map, const mfm_wifi_reading* readings, int count, double* x_m, double* y_m,
                            double* sigma_m);

/* ---- locators ---- */
void mfm_options_default(mfm_options* options);
void mfm_start_default(mfm_start* start);
/** Makes a locator over `map` (may be NULL in MFM_MODE_PDR). `options` NULL: the defaults. */
mfm_status mfm_locator_create(const mfm_map* map, const mfm_options* options, const mfm_start* start, mfm_locator** out);
/** NULL is allowed. */
void mfm_locator_destroy(mfm_locator* locator);

/** Samples, each stream in time order (acc and gyro strictly increasing; the magnetometer may
 *  repeat a time). A refused sample returns MFM_ERROR_SAMPLE and changes nothing (the locator
 *  goes on with the next). A magnetometer value that is not finite is accepted: it is judged by
 *  the magnetometer's plausibility check, which turns matching off (MFM_MATCH_MAG_FAULT). */
mfm_status mfm_push_acc(mfm_locator* locator, double t_s, double fx_mps2, double fy_mps2, double fz_mps2);
mfm_status mfm_push_gyro(mfm_locator* locator, double t_s, double wx_radps, double wy_radps, double wz_radps);
mfm_status mfm_push_mag(mfm_locator* locator, double t_s, double mx_uT, double my_uT, double mz_uT);
/** A Wi-Fi scan, scans in time order; a reading outside -150 .. 30 dBm or a BSSID wider than 48
 *  bits refuses the scan (MFM_ERROR_SAMPLE). With a start of MFM_POSITION_UNKNOWN or
 *  MFM_POSITION_WIFI and a map with fingerprints, its fix is handed to the bank of hypotheses
 *  at once (it holds from the latest sample pushed; with MFM_POSITION_WIFI push only the scans
 *  after the one whose fix started it); otherwise it is counted and unused. */
mfm_status mfm_push_wifi(mfm_locator* locator, double t_s, const mfm_wifi_reading* readings, int count);
/** Barometric pressure [hPa]: checked and counted; unused until maps hold several floors. */
mfm_status mfm_push_pressure(mfm_locator* locator, double t_s, double pressure_hPa);

/** The oldest queued output epoch: 1 and *epoch filled, 0 if none is queued, or a negative
 *  mfm_status on a bad argument. */
int mfm_pop_epoch(mfm_locator* locator, mfm_epoch* epoch);
/** What a locator has done so far. */
typedef struct mfm_info {
  int aligned;              /**< 1 once the phone's attitude is aligned (a near-still period, or enough data) */
  int started;              /**< 1 once the first output epoch (at or after the start time) is out */
  long attempts, fixes;     /**< matching attempts and accepted fixes (of the best hypothesis) */
  int hypotheses_made;      /**< hypotheses the start asked for (a bank prunes those its compass prior rules out), or a seeded bank's seeds once made; 1: one Locator */
  int respreads;            /**< times a lost best was re-spread */
  double converged_at_s;    /**< when the bank first converged (NaN: not yet, or one Locator) */
  double mag_fault_s;       /**< time without matching for an implausible magnetometer [s] */
  long samples_refused;     /**< pushes that returned MFM_ERROR_SAMPLE */
  long wifi_scans, wifi_used; /**< scans accepted, and their fixes handed to the bank */
  long pressure_samples;
  long epochs_dropped;      /**< output epochs overwritten before mfm_pop_epoch (pop more often) */
} mfm_info;

mfm_status mfm_locator_info(const mfm_locator* locator, mfm_info* info);

#ifdef __cplusplus
}
#endif

#endif /* MFM_MFM_H */
