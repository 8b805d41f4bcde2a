// Benchmark peer: OpenSubdiv (Far, CPU, single thread) on the same meshes as
// bench_subdivision.py. Built and run by that script when g++ and libosd-dev exist.
//
// usage: osd_bench torus NU NV LEVEL | osd_bench cube LEVEL | osd_bench prism N LEVEL
// prints: vertices topology_ms interpolate_ms stencil_build_ms stencil_apply_ms check
//         peak_rss_kb
// The stencil table is Far::StencilTableReal<double> (double weights, as cgdsl's).
// With OSD_COLD_ONLY set in the environment: topology + positions only (peak RSS figure).
#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/stencilTable.h>
#include <opensubdiv/far/stencilTableFactory.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <sys/resource.h>

using namespace OpenSubdiv;
using Clock = std::chrono::steady_clock;

struct Point {
    double p[3];
    void Clear(void* = 0) { p[0] = p[1] = p[2] = 0.0; }
    void AddWithWeight(Point const& s, double w) {
        p[0] += w * s.p[0];
        p[1] += w * s.p[1];
        p[2] += w * s.p[2];
    }
};

// Peak RSS in kB (VmHWM). main() resets it first: a child of a large process would
// otherwise report its parent's peak (ru_maxrss and VmHWM survive fork + exec).
static long peak_rss_kb() {
    FILE* f = std::fopen("/proc/self/status", "r");
    char line[256];
    long kb = -1;
    while (f && std::fgets(line, sizeof line, f))
        if (!std::strncmp(line, "VmHWM:", 6)) kb = std::atol(line + 6);
    if (f) std::fclose(f);
    if (kb < 0) {
        struct rusage ru;
        getrusage(RUSAGE_SELF, &ru);
        kb = ru.ru_maxrss;
    }
    return kb;
}

static double ms(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

int main(int argc, char** argv) {
    if (FILE* f = std::fopen("/proc/self/clear_refs", "w")) {  // reset the peak RSS
        std::fputs("5", f);
        std::fclose(f);
    }
    std::vector<Point> verts;
    std::vector<int> counts, idx;
    int level = 0;
    if (argc == 5 && !std::strcmp(argv[1], "torus")) {
        int nu = std::atoi(argv[2]), nv = std::atoi(argv[3]);
        level = std::atoi(argv[4]);
        for (int i = 0; i < nu; ++i)
            for (int j = 0; j < nv; ++j) {
                double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv;
                verts.push_back({{(2 + std::cos(v)) * std::cos(u), (2 + std::cos(v)) * std::sin(u),
                                  std::sin(v)}});
                counts.push_back(4);
                int a = i * nv + j, b = ((i + 1) % nu) * nv + j;
                int c = ((i + 1) % nu) * nv + (j + 1) % nv, d = i * nv + (j + 1) % nv;
                idx.insert(idx.end(), {a, b, c, d});
            }
    } else if (argc == 3 && !std::strcmp(argv[1], "cube")) {
        level = std::atoi(argv[2]);
        double c[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                          {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
        for (auto& q : c) verts.push_back({{q[0], q[1], q[2]}});
        int f[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                       {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
        for (auto& q : f) {
            counts.push_back(4);
            idx.insert(idx.end(), q, q + 4);
        }
    } else if (argc == 4 && !std::strcmp(argv[1], "prism")) {
        // an N-gonal prism: bottom ring 0..N-1, top ring N..2N-1 (as bench_subdivision.py)
        int n = std::atoi(argv[2]);
        level = std::atoi(argv[3]);
        for (int z = 0; z < 2; ++z)
            for (int i = 0; i < n; ++i)
                verts.push_back({{std::cos(2 * M_PI * i / n), std::sin(2 * M_PI * i / n),
                                  (double)z}});
        counts.push_back(n);
        for (int i = n - 1; i >= 0; --i) idx.push_back(i);
        counts.push_back(n);
        for (int i = 0; i < n; ++i) idx.push_back(n + i);
        for (int i = 0; i < n; ++i) {
            counts.push_back(4);
            idx.insert(idx.end(), {i, (i + 1) % n, n + (i + 1) % n, n + i});
        }
    } else {
        std::fprintf(stderr,
                     "usage: osd_bench torus NU NV LEVEL | cube LEVEL | prism N LEVEL\n");
        return 2;
    }
    Far::TopologyDescriptor desc;
    desc.numVertices = (int)verts.size();
    desc.numFaces = (int)counts.size();
    desc.numVertsPerFace = counts.data();
    desc.vertIndicesPerFace = idx.data();
    Sdc::Options opts;
    opts.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
    typedef Far::TopologyRefinerFactory<Far::TopologyDescriptor> Factory;

    auto t0 = Clock::now();
    Far::TopologyRefiner* refiner =
        Factory::Create(desc, Factory::Options(Sdc::SCHEME_CATMARK, opts));
    refiner->RefineUniform(Far::TopologyRefiner::UniformOptions(level));
    auto t1 = Clock::now();
    std::vector<Point> buf(refiner->GetNumVerticesTotal());
    std::copy(verts.begin(), verts.end(), buf.begin());
    Far::PrimvarRefinerReal<double> primvar(*refiner);
    Point* src = buf.data();
    for (int l = 1; l <= level; ++l) {
        Point* dst = src + refiner->GetLevel(l - 1).GetNumVertices();
        primvar.Interpolate(l, src, dst);
        src = dst;
    }
    auto t2 = Clock::now();
    if (std::getenv("OSD_COLD_ONLY")) {  // topology + positions only: for the peak RSS
        std::printf("%d %.3f %.3f 0 0 0 %ld\n", refiner->GetLevel(level).GetNumVertices(),
                    ms(t0, t1), ms(t1, t2), peak_rss_kb());
        delete refiner;
        return 0;
    }
    Far::StencilTableFactoryReal<double>::Options so;
    so.generateIntermediateLevels = false;
    so.generateOffsets = true;
    Far::StencilTableReal<double> const* table =
        Far::StencilTableFactoryReal<double>::Create(*refiner, so);
    auto t3 = Clock::now();
    std::vector<Point> out(table->GetNumStencils());
    table->UpdateValues(verts.data(), out.data());
    auto t4 = Clock::now();
    int nv = refiner->GetLevel(level).GetNumVertices();
    double check = src[nv - 1].p[0] - out[nv - 1].p[0];
    std::printf("%d %.3f %.3f %.3f %.3f %.3g %ld\n", nv, ms(t0, t1), ms(t1, t2), ms(t2, t3),
                ms(t3, t4), check, peak_rss_kb());
    delete table;
    delete refiner;
    return 0;
}
