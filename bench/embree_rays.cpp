// Native Embree 3, for the README's comparison: the same mesh and points as the Rust benchmark,
// cast straight down in the given order, either one ray at a time (rtcIntersect1) or as packets of
// 16 consecutive rays flagged coherent (rtcIntersect16), the way Embree is quickest on path-ordered
// rays.
//   embree_rays MESH.stl POINTS.bin REPEATS [1|16]  ->  prints "<rays per second> <hits>"
// POINTS.bin is x,y pairs of little-endian f64. Built by bench/run:
//   g++ -O3 -march=native -o embree_rays bench/embree_rays.cpp -lembree3
#include <embree3/rtcore.h>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 4 && argc != 5) { std::fprintf(stderr, "usage: embree_rays MESH.stl POINTS.bin REPEATS [1|16]\n"); return 2; }
    std::ifstream stl(argv[1], std::ios::binary);
    std::vector<char> bytes((std::istreambuf_iterator<char>(stl)), {});
    uint32_t n = *reinterpret_cast<uint32_t*>(&bytes[80]);
    std::ifstream pts(argv[2], std::ios::binary);
    std::vector<char> raw((std::istreambuf_iterator<char>(pts)), {});
    const double* xy = reinterpret_cast<const double*>(raw.data());
    size_t points = raw.size() / 16;
    int repeats = std::atoi(argv[3]);
    bool packets = argc == 5 && std::atoi(argv[4]) == 16;

    RTCDevice device = rtcNewDevice("threads=1");
    RTCScene scene = rtcNewScene(device);
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    float* v = (float*)rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * n);
    unsigned* idx = (unsigned*)rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), n);
    float top = -1e30f;
    for (uint32_t t = 0; t < n; t++) {
        const float* f = reinterpret_cast<const float*>(&bytes[84 + 50 * t + 12]);
        for (int k = 0; k < 9; k++) { v[9 * t + k] = f[k]; }
        for (int k = 0; k < 3; k++) { idx[3 * t + k] = 3 * t + k; if (f[3 * k + 2] > top) top = f[3 * k + 2]; }
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometry(scene, geom);
    rtcReleaseGeometry(geom);
    rtcCommitScene(scene);

    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    if (packets) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    size_t hits = 0;
    auto start = std::chrono::steady_clock::now();
    for (int r = 0; r < repeats; r++) {
        if (packets) {
            for (size_t i = 0; i < points; i += 16) {
                alignas(64) RTCRayHit16 rh;
                alignas(64) int valid[16];
                for (size_t k = 0; k < 16; k++) {
                    size_t p = i + k < points ? i + k : i;
                    valid[k] = i + k < points ? -1 : 0;
                    rh.ray.org_x[k] = (float)xy[2 * p]; rh.ray.org_y[k] = (float)xy[2 * p + 1]; rh.ray.org_z[k] = top + 1.0f;
                    rh.ray.dir_x[k] = 0; rh.ray.dir_y[k] = 0; rh.ray.dir_z[k] = -1;
                    rh.ray.tnear[k] = 0; rh.ray.tfar[k] = 1e30f; rh.ray.mask[k] = -1; rh.ray.flags[k] = 0; rh.ray.time[k] = 0;
                    rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
                }
                rtcIntersect16(valid, scene, &context, &rh);
                for (size_t k = 0; k < 16 && i + k < points; k++) hits += rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
            }
            continue;
        }
        for (size_t i = 0; i < points; i++) {
            RTCRayHit rh;
            rh.ray.org_x = (float)xy[2 * i]; rh.ray.org_y = (float)xy[2 * i + 1]; rh.ray.org_z = top + 1.0f;
            rh.ray.dir_x = 0; rh.ray.dir_y = 0; rh.ray.dir_z = -1;
            rh.ray.tnear = 0; rh.ray.tfar = 1e30f; rh.ray.mask = -1; rh.ray.flags = 0; rh.ray.time = 0;
            rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
            rtcIntersect1(scene, &context, &rh);
            hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        }
    }
    double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("%.0f %zu\n", points * repeats / secs, hits / repeats);
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
    return 0;
}
