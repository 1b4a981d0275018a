#pragma once
/// DistanceField's interpolant on the four double lanes of AVX2 (with FMA), for the mapping
/// library's own hot loops (distanceAndGradientBatch and the map term's kernel): private to
/// mapping/src, so the public header needs no intrinsics.
#include "fleetmpc/mapping/distance_field.hpp"

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define FLEETMPC_FIELD_LANES 1

namespace fleetmpc {

/// A field's constants broadcast once per batch; query() answers four points.
class DistanceFieldLanes {
 public:
  explicit DistanceFieldLanes(const DistanceField& f)
      : field_(f),
        lox_(_mm256_set1_pd(f.volume_.min.x())),
        loy_(_mm256_set1_pd(f.volume_.min.y())),
        loz_(_mm256_set1_pd(f.volume_.min.z())),
        hix_(_mm256_set1_pd(f.volume_.max.x())),
        hiy_(_mm256_set1_pd(f.volume_.max.y())),
        hiz_(_mm256_set1_pd(f.volume_.max.z())),
        ih_(_mm256_set1_pd(f.inv_h_)),
        last_x_(_mm_set1_epi32(f.n_[0] - 2)),
        last_y_(_mm_set1_epi32(f.n_[1] - 2)),
        last_z_(_mm_set1_epi32(f.n_[2] - 2)),
        sy_(f.n_[0]),
        sz_(f.n_[0] * f.n_[1]),  // < 2^31 where usable()
        vsy_(_mm_set1_epi32(sy_)),
        vsz_(_mm_set1_epi32(sz_)),
        base_(f.dist_.data()) {}

  /// Whether node indices fit the gathers' 32-bit lanes (else the caller takes the scalar rule).
  bool usable() const { return field_.int32_index_; }

  /// distanceAndGradient at the four points (px, py, pz), lane by lane the same arithmetic:
  /// interpolate() on four lanes when all four lie inside volume(), else the scalar rule for each.
  void query(__m256d px, __m256d py, __m256d pz, __m256d* d, __m256d* gx, __m256d* gy,
             __m256d* gz) const {
    __m256d out[4];
    evaluate<false>(px, py, pz, out);
    *d = out[0];
    *gx = out[1];
    *gy = out[2];
    *gz = out[3];
  }
  /// query() and the distance's Hessian: out = {d, gx, gy, gz, hxx, hxy, hxz, hyy, hyz, hzz}.
  /// Inside a cell the trilinear interpolant's (no diagonal: it is linear along each axis);
  /// outside volume() that of the lower-bound rule (scalarRule).
  void queryWithHessian(__m256d px, __m256d py, __m256d pz, __m256d out[10]) const {
    evaluate<true>(px, py, pz, out);
  }

 private:
  // query() and queryWithHessian().
  template <bool kHessian>
  void evaluate(__m256d px, __m256d py, __m256d pz, __m256d* out) const {
    // Inside on every axis (ordered compares: NaN is outside, and takes the scalar rule).
    const __m256d inside = _mm256_and_pd(
        _mm256_and_pd(
            _mm256_and_pd(_mm256_cmp_pd(px, lox_, _CMP_GE_OQ), _mm256_cmp_pd(px, hix_, _CMP_LE_OQ)),
            _mm256_and_pd(_mm256_cmp_pd(py, loy_, _CMP_GE_OQ),
                          _mm256_cmp_pd(py, hiy_, _CMP_LE_OQ))),
        _mm256_and_pd(_mm256_cmp_pd(pz, loz_, _CMP_GE_OQ), _mm256_cmp_pd(pz, hiz_, _CMP_LE_OQ)));
    if (_mm256_movemask_pd(inside) != 0xF) {
      scalarRule(px, py, pz, kHessian, out);
      return;
    }
    const __m256d ux = _mm256_mul_pd(_mm256_sub_pd(px, lox_), ih_);
    const __m256d uy = _mm256_mul_pd(_mm256_sub_pd(py, loy_), ih_);
    const __m256d uz = _mm256_mul_pd(_mm256_sub_pd(pz, loz_), ih_);
    const __m128i cx = _mm_min_epi32(_mm256_cvttpd_epi32(ux), last_x_);
    const __m128i cy = _mm_min_epi32(_mm256_cvttpd_epi32(uy), last_y_);
    const __m128i cz = _mm_min_epi32(_mm256_cvttpd_epi32(uz), last_z_);
    const __m256d tx = _mm256_sub_pd(ux, _mm256_cvtepi32_pd(cx));
    const __m256d ty = _mm256_sub_pd(uy, _mm256_cvtepi32_pd(cy));
    const __m256d tz = _mm256_sub_pd(uz, _mm256_cvtepi32_pd(cz));
    const __m128i i000 =
        _mm_add_epi32(cx, _mm_add_epi32(_mm_mullo_epi32(cy, vsy_), _mm_mullo_epi32(cz, vsz_)));
    const __m128i i001 = _mm_add_epi32(i000, vsz_);
    // Gathers: measured faster on this VM than 8-byte loads of x-adjacent corner pairs with a
    // 4 x 4 transpose per z layer (743 vs 812 ns per factory_map term pass).
    const auto corner = [&](__m128i index, int offset) {
      return _mm256_cvtps_pd(_mm_i32gather_ps(base_ + offset, index, 4));
    };
    const __m256d c000 = corner(i000, 0), c100 = corner(i000, 1), c010 = corner(i000, sy_),
                  c110 = corner(i000, sy_ + 1);
    const __m256d c001 = corner(i001, 0), c101 = corner(i001, 1), c011 = corner(i001, sy_),
                  c111 = corner(i001, sy_ + 1);
    const __m256d c00 = lerp(c000, c100, tx), c10 = lerp(c010, c110, tx);
    const __m256d c01 = lerp(c001, c101, tx), c11 = lerp(c011, c111, tx);
    const __m256d c0 = lerp(c00, c10, ty), c1 = lerp(c01, c11, ty);
    const __m256d dx0 = lerp(_mm256_sub_pd(c100, c000), _mm256_sub_pd(c110, c010), ty);
    const __m256d dx1 = lerp(_mm256_sub_pd(c101, c001), _mm256_sub_pd(c111, c011), ty);
    out[0] = lerp(c0, c1, tz);
    out[1] = _mm256_mul_pd(lerp(dx0, dx1, tz), ih_);
    out[2] = _mm256_mul_pd(lerp(_mm256_sub_pd(c10, c00), _mm256_sub_pd(c11, c01), tz), ih_);
    out[3] = _mm256_mul_pd(_mm256_sub_pd(c1, c0), ih_);
    if (kHessian) {
      // Mixed second differences of the cell's corners, interpolated along the third axis.
      const __m256d ih2 = _mm256_mul_pd(ih_, ih_);
      const __m256d exy0 = _mm256_sub_pd(_mm256_sub_pd(c110, c010), _mm256_sub_pd(c100, c000));
      const __m256d exy1 = _mm256_sub_pd(_mm256_sub_pd(c111, c011), _mm256_sub_pd(c101, c001));
      const __m256d zero = _mm256_setzero_pd();
      out[4] = zero;
      out[5] = _mm256_mul_pd(lerp(exy0, exy1, tz), ih2);
      out[6] = _mm256_mul_pd(_mm256_sub_pd(dx1, dx0), ih2);
      out[7] = zero;
      out[8] = _mm256_mul_pd(_mm256_sub_pd(_mm256_sub_pd(c11, c01), _mm256_sub_pd(c10, c00)), ih2);
      out[9] = zero;
    }
  }

  static __m256d lerp(__m256d lo, __m256d hi, __m256d t) {  // lo + t (hi - lo), as interpolate()
    return _mm256_fmadd_pd(t, _mm256_sub_pd(hi, lo), lo);
  }

  // Out of line and rare (a point outside the node box): keeps evaluate() small where it is
  // inlined. Value and gradient by the scalar rule; the Hessian of that rule where asked:
  // outside, d = D(c) - |p - c| with c = clamp(p) moving along the unclamped axes only (P) and
  // n = (p - c) / s along the clamped ones (Q = I - P), so H = P Hess D(c) P - (Q - n n') / s,
  // Hess D(c) from the interpolant at c (always inside); 0 where the bound is 0.
  __attribute__((noinline)) void scalarRule(__m256d px, __m256d py, __m256d pz, bool hessian,
                                            __m256d* out) const {
    alignas(32) double p[3][4], c[3][4], v[10][4];
    _mm256_store_pd(p[0], px);
    _mm256_store_pd(p[1], py);
    _mm256_store_pd(p[2], pz);
    const Vec3 &lo = field_.volume_.min, &hi = field_.volume_.max;
    for (int l = 0; l < 4; ++l) {
      Vec3 g;
      v[0][l] = field_.distanceAndGradient(Vec3(p[0][l], p[1][l], p[2][l]), &g);
      for (int a = 0; a < 3; ++a) {
        v[1 + a][l] = g[a];
        c[a][l] = detail::clampTo(p[a][l], lo[a], hi[a]);
      }
    }
    if (hessian) {
      __m256d at_c[10];
      evaluate<true>(_mm256_load_pd(c[0]), _mm256_load_pd(c[1]), _mm256_load_pd(c[2]), at_c);
      alignas(32) double hc[6][4];
      for (int i = 0; i < 6; ++i) _mm256_store_pd(hc[i], at_c[4 + i]);
      static constexpr int kRow[6] = {0, 0, 0, 1, 1, 2}, kCol[6] = {0, 1, 2, 1, 2, 2};
      for (int l = 0; l < 4; ++l) {
        const Vec3 o(p[0][l] - c[0][l], p[1][l] - c[1][l], p[2][l] - c[2][l]);
        const double s2 = o.squaredNorm(), s = std::sqrt(s2);
        for (int i = 0; i < 6; ++i) {
          const int r = kRow[i], k = kCol[i];
          if (s2 == 0.0) {  // inside (or on the box): the interpolant's
            v[4 + i][l] = hc[i][l];
          } else if (v[0][l] <= 0.0) {  // the bound is 0 (NaN fails this and stays NaN)
            v[4 + i][l] = 0.0;
          } else {
            const bool free_r = o[r] == 0.0, free_k = o[k] == 0.0;  // unclamped axes
            const double along = (free_r && free_k) ? hc[i][l] : 0.0;
            const double q = (r == k && !free_r) ? 1.0 : 0.0;
            v[4 + i][l] = along - (q - o[r] * o[k] / s2) / s;
          }
        }
      }
    }
    for (int i = 0; i < (hessian ? 10 : 4); ++i) out[i] = _mm256_load_pd(v[i]);
  }

  const DistanceField& field_;
  __m256d lox_, loy_, loz_, hix_, hiy_, hiz_, ih_;
  __m128i last_x_, last_y_, last_z_;
  int sy_, sz_;
  __m128i vsy_, vsz_;
  const DistanceField::Node* base_;
};

}  // namespace fleetmpc

#endif
