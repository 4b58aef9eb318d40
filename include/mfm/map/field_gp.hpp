#pragma once
/// @file map/field_gp.hpp
/// A Gaussian-process field model for the grid map (wave 2, 5/6): an alternative to Eq. 6's
/// inverse-distance fill that also predicts the measured cells (smoothing the survey's noise) and
/// gives every cell a predictive standard deviation.
///
/// Model, per field component k (east, north, up) independently:
///   B_k(p) = mu_k + f_k(p) + e,   f_k ~ GP(0, RBF(lengthscale, sigma_f)),   e ~ N(0, sigma_n^2),
/// mu_k the survey's mean of that component. The GP is the reduced-rank Hilbert-space
/// approximation (Solin and Sarkka, Statistics and Computing 30, 2020; used for magnetic maps by
/// Solin et al., IEEE T-RO 34(4), 2018): on a square domain [c - L, c + L]^2 the kernel is
/// expanded in the Dirichlet Laplacian's eigenfunctions
///   phi_j(p) = prod_d L^-1/2 sin(pi j_d (p_d - c_d + L) / (2 L)),  sqrt(lambda_j) = pi |j| / (2 L),
/// weighted by the RBF's 2-D spectral density S(w) = sigma_f^2 2 pi l^2 exp(-l^2 w^2 / 2).
///
/// Tiles: one basis over a whole floor would need tens of thousands of functions at a 1 m
/// lengthscale, so each component's floor is covered by square tiles whose centres lie on a lattice
/// of pitch T = max(tile_lengthscales x l, min_tile_m); tile t fits the data within T + 3 l of its
/// centre (correlation e^-4.5 beyond) on a basis domain of half-width L = T + 4 l, J x J functions
/// with J resolving frequencies up to 3.5 / l (where the RBF's spectral density has fallen to 0.2 %),
/// and predicts within T of its centre. A cell's value is the blend of the four tiles around it
/// (bilinear hat weights between tile centres, each divided by that tile's predictive variance,
/// renormalised over the tiles that exist), its variance the same weighted mean.
///
/// Data: each source (io::FieldSample::source: a survey walk, a robot sequence) is cut into pieces
/// of `cv_segment_s` from its first sample, and samples are pooled into square bins of one piece
/// each; a bin is one observation of its mean field at its mean position with white noise sigma_n.
/// The survey's errors are not white along a walk (attitude, hand sway): taking every 100 Hz
/// sample as an independent observation drives the likelihood to sigma_f ~ 10^5 uT on the Aalto
/// data, and small bins to lengthscales of 0.2 m on the IPIN walks. The bin side is therefore the
/// length over which a piece's errors are taken as one, and is chosen per component from
/// `bin_candidates_m` by predicting each piece from the others (another pass of the same walk, or
/// another walk): within each fit patch, every piece's samples (in 0.1 m bins, the same target for
/// every candidate) are predicted by the exact GP on the other pieces' bins with the
/// hyperparameters fitted at that bin side; the candidate of least mean squared error wins. With a
/// single piece there is nothing to predict from, and `bin_candidates_m.front()` is taken.
///
/// Hyperparameters (lengthscale, sigma_f, sigma_n) per component: maximum of the exact GP's log
/// marginal likelihood on the bins of the `fit_patches` squares of side patch_m (a lattice) holding
/// the most bins, at most max_patch_bins each (a seeded subsample beyond), summed over the patches
/// (Ceres' gradient solver on an analytic gradient, tests/lib/test_field_gp.cpp checks it against
/// central differences); the lengthscale within [min_lengthscale_m, max_lengthscale_m].

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <vector>
#include <vector>

#include "mfm/io/field_samples.hpp"
#include "mfm/map/magnetic_map.hpp"

namespace mfm::map {

struct FieldGpOptions {
  /// Sides of the bins samples are pooled into, tried in turn [m] (see the file comment); the first
  /// is taken when there is one source only.
  std::vector<double> bin_candidates_m = {0.3, 0.05, 0.1, 0.2, 0.6};
  double patch_m = 6.0;              ///< side of the squares the hyperparameters are fitted on [m]
  int fit_patches = 4;               ///< that many squares, most bins first
  int max_patch_bins = 600;          ///< bins of one square at most (a seeded subsample beyond)
  int max_cv_targets = 300;          ///< held-out 0.1 m bins of one piece in one square at most
  double cv_segment_s = 20.0;        ///< sources are cut into pieces of this duration [s]
  double min_lengthscale_m = 0.15;   ///< bounds of the lengthscale [m]
  double max_lengthscale_m = 10.0;
  double tile_lengthscales = 3.0;    ///< tile pitch in lengthscales
  double min_tile_m = 1.0;           ///< tile pitch at least [m]
  int max_fit_iterations = 100;      ///< Ceres iterations per component
};

/// Hyperparameters of one component's GP.
struct FieldGpHyper {
  double lengthscale_m = 1.5;
  double sigma_f_uT = 5.0;
  double sigma_n_uT = 1.0;
  double mean_uT = 0;                 ///< mu_k, the survey's mean
  double bin_m = 0;                   ///< the bin side chosen
  double cv_rms_uT = 0;               ///< its cross-source prediction RMS (0: not cross-validated)
  double neg_log_ml = 0;              ///< negative log marginal likelihood at the fit, summed over the fit patches
  int iterations = 0;                 ///< Ceres iterations taken
  bool converged = false;             ///< Ceres reported convergence
};

/// What fit_field_gp() did.
struct FieldGpReport {
  std::array<FieldGpHyper, 3> hyper;  ///< east, north, up
  std::size_t samples = 0;
  int sources = 0;                    ///< distinct io::FieldSample::source values
  int pieces = 0;                     ///< the sources cut into cv_segment_s pieces
  std::vector<double> bin_candidates_m;                  ///< as in the options
  std::vector<std::array<double, 3>> cv_rms_uT;           ///< per candidate and component; empty if one piece
  std::array<int, 3> tiles{};         ///< per component, tiles with data (predicting)
  std::array<int, 3> basis_per_tile{};  ///< per component, m = J x J basis functions of one tile
  std::array<std::size_t, 3> bins{};      ///< per component, bins of the chosen side
  int cells_predicted = 0;            ///< valid cells given a GP value
  double fit_s = 0, predict_s = 0;    ///< wall time of the hyperparameter fit and of the prediction
};

/// The tiled reduced-rank GP of the field from `samples` (finite, not empty), evaluated at the
/// centre of every valid cell of `map`: each valid cell's field becomes the GP's posterior mean and
/// its field_sd_uT() the posterior standard deviation of the latent field, the RMS over the three
/// components (what the cell is believed to be off by, the noise sigma_n not included). Which cells
/// are valid is left as it was (the caller's raster with or without Eq. 6 decides the coverage);
/// sample counts and spreads are kept. Sets meta.creation.field_model = "gp".
/// Throws std::invalid_argument for no samples, a non-finite one, or options not > 0 (bounds
/// ordered); std::runtime_error if a fit fails.
FieldGpReport fit_field_gp(const std::vector<io::FieldSample>& samples, MagneticMap& map,
                           const FieldGpOptions& options = {});

namespace detail {

/// Negative log marginal likelihood of an exact GP (RBF + white noise, zero mean) on points p with
/// values y, and, if `grad` is not null, its gradient with respect to (log lengthscale,
/// log sigma_f, log sigma_n). Exposed for tests; +inf if the kernel matrix is not positive definite.
double gp_neg_log_ml(const std::vector<Eigen::Vector2d>& p, const Eigen::VectorXd& y, double lengthscale_m,
                     double sigma_f, double sigma_n, Eigen::Vector3d* grad = nullptr);

}  // namespace detail

}  // namespace mfm::map
