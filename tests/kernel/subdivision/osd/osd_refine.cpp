// Test harness: refine a mesh uniformly with OpenSubdiv (Far::TopologyRefiner +
// Far::PrimvarRefiner, Catmark scheme) and print the points and faces of the last level.
//
// stdin:  nverts nfaces
//         x y z                  (nverts lines)
//         n i0 .. i{n-1}         (nfaces lines)
//         ncreases, then i j sharpness lines
//         ncorners, then i sharpness lines
//         boundary levels limit  (boundary: 1 = edge-only, 2 = edge-and-corner;
//                                 limit: 1 = also print limit positions and tangents)
// stdout: nverts nfaces of the last level, then "x y z" lines (%.17g), then face lines;
//         with limit, then per vertex "px py pz t1x t1y t1z t2x t2y t2z".
#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>

#include <cstdio>
#include <vector>

using namespace OpenSubdiv;

struct Point {
    double p[3];
    void Clear() { p[0] = p[1] = p[2] = 0.0; }
    void AddWithWeight(Point const& src, double w) {
        p[0] += (double)w * src.p[0];
        p[1] += (double)w * src.p[1];
        p[2] += (double)w * src.p[2];
    }
};

int main() {
    int nv = 0, nf = 0;
    if (std::scanf("%d %d", &nv, &nf) != 2) return 2;
    std::vector<Point> verts(nv);
    for (int i = 0; i < nv; ++i)
        if (std::scanf("%lf %lf %lf", &verts[i].p[0], &verts[i].p[1], &verts[i].p[2]) != 3) return 2;
    std::vector<int> counts(nf), indices;
    for (int f = 0; f < nf; ++f) {
        if (std::scanf("%d", &counts[f]) != 1) return 2;
        for (int k = 0; k < counts[f]; ++k) {
            int i;
            if (std::scanf("%d", &i) != 1) return 2;
            indices.push_back(i);
        }
    }
    int nc = 0;
    if (std::scanf("%d", &nc) != 1) return 2;
    std::vector<int> creasePairs(2 * nc);
    std::vector<float> creaseW(nc);
    for (int c = 0; c < nc; ++c)
        if (std::scanf("%d %d %f", &creasePairs[2 * c], &creasePairs[2 * c + 1], &creaseW[c]) != 3)
            return 2;
    int nk = 0;
    if (std::scanf("%d", &nk) != 1) return 2;
    std::vector<int> cornerIdx(nk);
    std::vector<float> cornerW(nk);
    for (int c = 0; c < nk; ++c)
        if (std::scanf("%d %f", &cornerIdx[c], &cornerW[c]) != 2) return 2;
    int boundary = 1, levels = 1, limit = 0;
    if (std::scanf("%d %d %d", &boundary, &levels, &limit) != 3) return 2;

    Far::TopologyDescriptor desc;
    desc.numVertices = nv;
    desc.numFaces = nf;
    desc.numVertsPerFace = counts.data();
    desc.vertIndicesPerFace = indices.data();
    desc.numCreases = nc;
    desc.creaseVertexIndexPairs = creasePairs.data();
    desc.creaseWeights = creaseW.data();
    desc.numCorners = nk;
    desc.cornerVertexIndices = cornerIdx.data();
    desc.cornerWeights = cornerW.data();

    Sdc::Options opts;
    opts.SetVtxBoundaryInterpolation(boundary == 2 ? Sdc::Options::VTX_BOUNDARY_EDGE_AND_CORNER
                                                   : Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
    opts.SetCreasingMethod(Sdc::Options::CREASE_UNIFORM);
    typedef Far::TopologyRefinerFactory<Far::TopologyDescriptor> Factory;
    Far::TopologyRefiner* refiner =
        Factory::Create(desc, Factory::Options(Sdc::SCHEME_CATMARK, opts));
    if (!refiner) return 3;
    Far::TopologyRefiner::UniformOptions uo(levels);
    uo.fullTopologyInLastLevel = true;
    refiner->RefineUniform(uo);

    std::vector<Point> buf(refiner->GetNumVerticesTotal());
    for (int i = 0; i < nv; ++i) buf[i] = verts[i];
    Far::PrimvarRefinerReal<double> primvar(*refiner);
    Point* src = buf.data();
    for (int level = 1; level <= levels; ++level) {
        Point* dst = src + refiner->GetLevel(level - 1).GetNumVertices();
        primvar.Interpolate(level, src, dst);
        src = dst;
    }
    Far::TopologyLevel const& last = refiner->GetLevel(levels);
    std::printf("%d %d\n", last.GetNumVertices(), last.GetNumFaces());
    for (int i = 0; i < last.GetNumVertices(); ++i)
        std::printf("%.17g %.17g %.17g\n", src[i].p[0], src[i].p[1], src[i].p[2]);
    for (int f = 0; f < last.GetNumFaces(); ++f) {
        Far::ConstIndexArray fv = last.GetFaceVertices(f);
        std::printf("%d", fv.size());
        for (int k = 0; k < fv.size(); ++k) std::printf(" %d", fv[k]);
        std::printf("\n");
    }
    if (limit) {
        std::vector<Point> pos(last.GetNumVertices()), tan1(pos.size()), tan2(pos.size());
        Point *p = pos.data(), *t1 = tan1.data(), *t2 = tan2.data();
        primvar.Limit(src, p, t1, t2);
        for (size_t i = 0; i < pos.size(); ++i)
            std::printf("%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", pos[i].p[0],
                        pos[i].p[1], pos[i].p[2], tan1[i].p[0], tan1[i].p[1], tan1[i].p[2],
                        tan2[i].p[0], tan2[i].p[1], tan2[i].p[2]);
    }
    delete refiner;
    return 0;
}
