// Benchmark peer: OpenSubdiv (Far, CPU, single thread) on the same meshes as
// bench_subdivision.py. Built and run by that script when g++ and libosd-dev exist.
//
// usage: osd_bench torus NU NV LEVEL | osd_bench cube LEVEL
// prints: vertices topology_ms interpolate_ms stencil_build_ms stencil_apply_ms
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

static double ms(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

int main(int argc, char** argv) {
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
    } else {
        std::fprintf(stderr, "usage: osd_bench torus NU NV LEVEL | osd_bench cube LEVEL\n");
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
    Far::StencilTableFactory::Options so;
    so.generateIntermediateLevels = false;
    so.generateOffsets = true;
    Far::StencilTable const* table = Far::StencilTableFactory::Create(*refiner, so);
    auto t3 = Clock::now();
    std::vector<Point> out(table->GetNumStencils());
    table->UpdateValues(verts.data(), out.data());
    auto t4 = Clock::now();
    int nv = refiner->GetLevel(level).GetNumVertices();
    double check = src[nv - 1].p[0] - out[nv - 1].p[0];
    std::printf("%d %.3f %.3f %.3f %.3f %.3g\n", nv, ms(t0, t1), ms(t1, t2), ms(t2, t3), ms(t3, t4),
                check);
    delete table;
    delete refiner;
    return 0;
}
