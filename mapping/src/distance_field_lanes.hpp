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
    // Inside on every axis (ordered compares: NaN is outside, and takes the scalar rule).
    const __m256d inside = _mm256_and_pd(
        _mm256_and_pd(
            _mm256_and_pd(_mm256_cmp_pd(px, lox_, _CMP_GE_OQ), _mm256_cmp_pd(px, hix_, _CMP_LE_OQ)),
            _mm256_and_pd(_mm256_cmp_pd(py, loy_, _CMP_GE_OQ),
                          _mm256_cmp_pd(py, hiy_, _CMP_LE_OQ))),
        _mm256_and_pd(_mm256_cmp_pd(pz, loz_, _CMP_GE_OQ), _mm256_cmp_pd(pz, hiz_, _CMP_LE_OQ)));
    if (_mm256_movemask_pd(inside) != 0xF) {
      scalarRule(px, py, pz, d, gx, gy, gz);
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
    *gx = _mm256_mul_pd(lerp(dx0, dx1, tz), ih_);
    *gy = _mm256_mul_pd(lerp(_mm256_sub_pd(c10, c00), _mm256_sub_pd(c11, c01), tz), ih_);
    *gz = _mm256_mul_pd(_mm256_sub_pd(c1, c0), ih_);
    *d = lerp(c0, c1, tz);
  }

 private:
  static __m256d lerp(__m256d lo, __m256d hi, __m256d t) {  // lo + t (hi - lo), as interpolate()
    return _mm256_fmadd_pd(t, _mm256_sub_pd(hi, lo), lo);
  }

  // Out of line and rare (a point outside the node box): keeps query() small where it is inlined.
  __attribute__((noinline)) void scalarRule(__m256d px, __m256d py, __m256d pz, __m256d* d,
                                            __m256d* gx, __m256d* gy, __m256d* gz) const {
    alignas(32) double x[4], y[4], z[4], dd[4], ggx[4], ggy[4], ggz[4];
    _mm256_store_pd(x, px);
    _mm256_store_pd(y, py);
    _mm256_store_pd(z, pz);
    for (int l = 0; l < 4; ++l) {
      Vec3 g;
      dd[l] = field_.distanceAndGradient(Vec3(x[l], y[l], z[l]), &g);
      ggx[l] = g.x();
      ggy[l] = g.y();
      ggz[l] = g.z();
    }
    *d = _mm256_load_pd(dd);
    *gx = _mm256_load_pd(ggx);
    *gy = _mm256_load_pd(ggy);
    *gz = _mm256_load_pd(ggz);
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
