#include <immintrin.h>
#include <chrono>
#include <cstdio>
#include <cstdint>
#include <vector>
#include <random>
#include <cstdlib>
int main(int argc,char**argv){
  const int N = argc>1? atoi(argv[1]) : 2048;
  const int NC = 10;
  std::vector<std::vector<double>> col(NC, std::vector<double>(N));
  for (auto& c: col) for (int i=0;i<N;++i) c[i]=i*1e-3;
  const int M = 1<<16;
  std::vector<uint32_t> idx(M); std::mt19937 r(1);
  for (auto& x: idx) x = r()%N;
  for (int mode=0; mode<5; ++mode){
    auto t0=std::chrono::steady_clock::now();
    __m512d accs[10]; for(auto&a:accs) a=_mm512_setzero_pd();
    const int R=200;
    for (int rep=0;rep<R;++rep)
    for (int k=0;k<M;k+=8){
      __m256i vi=_mm256_loadu_si256((const __m256i*)(idx.data()+k));
      for (int c=0;c<NC;++c){
        __m512d g;
        if (mode==0) g=_mm512_i32gather_pd(vi, col[c].data(), 8);
        else if (mode==1) { __m512i v64=_mm512_cvtepu32_epi64(vi); g=_mm512_i64gather_pd(v64,col[c].data(),8);}
        else if (mode==2) {
          __m256d lo=_mm256_i32gather_pd(col[c].data(), _mm256_castsi256_si128(vi), 8);
          __m256d hi=_mm256_i32gather_pd(col[c].data(), _mm256_extracti128_si256(vi,1), 8);
          g=_mm512_insertf64x4(_mm512_castpd256_pd512(lo),hi,1);
        } else if (mode==4) {
          __m512i v64=_mm512_cvtepu32_epi64(vi);
          __m256d lo=_mm256_i64gather_pd(col[c].data(), _mm512_castsi512_si256(v64), 8);
          __m256d hi=_mm256_i64gather_pd(col[c].data(), _mm512_extracti64x4_epi64(v64,1), 8);
          g=_mm512_insertf64x4(_mm512_castpd256_pd512(lo),hi,1);
        } else {
          __m128i q0=_mm256_castsi256_si128(vi), q1=_mm256_extracti128_si256(vi,1);
          __m128d a=_mm_i32gather_pd(col[c].data(), q0, 8);
          __m128d b=_mm_i32gather_pd(col[c].data(), _mm_srli_si128(q0,8), 8);
          __m128d cc=_mm_i32gather_pd(col[c].data(), q1, 8);
          __m128d d=_mm_i32gather_pd(col[c].data(), _mm_srli_si128(q1,8), 8);
          __m256d lo=_mm256_insertf128_pd(_mm256_castpd128_pd256(a),b,1);
          __m256d hi=_mm256_insertf128_pd(_mm256_castpd128_pd256(cc),d,1);
          g=_mm512_insertf64x4(_mm512_castpd256_pd512(lo),hi,1);
        }
        accs[c]=_mm512_add_pd(accs[c],g);
      }
    }
    double s=0; for(auto&a:accs) s+=_mm512_reduce_add_pd(a);
    double ns=std::chrono::duration<double,std::nano>(std::chrono::steady_clock::now()-t0).count();
    printf("mode %d N %d: %.2f ns per 8-gather (%.1f cycles at 3.3GHz) [%g]\n",mode,N,ns/(double(R)*M/8*NC),ns/(double(R)*M/8*NC)*3.3,s);
  }
}
