// OpenMesh oracle for the foundation benchmark (examples/bench_foundation.rs).
//
// For every OBJ path given: times OpenMesh::IO::read_mesh into a TriMesh with default traits
// (float points, half-edges with prev pointers) and the sum of neighbour ids over all one-rings
// (vv_range), and reports the memory of the loaded mesh per vertex, measured three ways:
//   - heap_bytes:     glibc mallinfo2() live heap (uordblks + hblkhd) after the load minus before it,
//                     i.e. what the mesh object still holds once the reader has returned. This is the
//                     figure comparable to darts' TriMesh::heap_bytes() (both include vector slack).
//   - rss_bytes:      growth of the resident set (/proc/self/statm) over the same first load; it also
//                     counts freed reader temporaries that glibc keeps mapped, so it is an upper bound.
//   - computed_bytes: n_vertices*sizeof(Vertex) + n_edges*sizeof(Edge) + n_faces*sizeof(Face) plus
//                     element size x count of every property (points, the per-element traits data),
//                     i.e. sizes without vector slack or allocator overhead.
// Timings: one untimed warm-up, then the median of --repeats runs (std::chrono::steady_clock).
// Prints one JSON object on stdout.
//
// Build: bench/build_openmesh.sh  (g++ -O2, links libOpenMeshCore from Debian libopenmesh-dev).

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

typedef OpenMesh::TriMesh_ArrayKernelT<> Mesh;

static double now_ms() {
  using namespace std::chrono;
  return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

static double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

static size_t live_heap() {
  struct mallinfo2 mi = mallinfo2();
  return mi.uordblks + mi.hblkhd;
}

static size_t rss_bytes() {
  long pages_total = 0, pages_resident = 0;
  FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  if (std::fscanf(f, "%ld %ld", &pages_total, &pages_resident) != 2) pages_resident = 0;
  std::fclose(f);
  return static_cast<size_t>(pages_resident) * static_cast<size_t>(sysconf(_SC_PAGESIZE));
}

static bool load(Mesh& mesh, const std::string& path) {
  OpenMesh::IO::Options opt;  // defaults: no normals, colours or texture coordinates requested
  return OpenMesh::IO::read_mesh(mesh, path, opt);
}

// Bytes of the properties of one element kind. A property whose element size OpenMesh cannot state
// (IO::UnknownSize: the per-element traits structs VertexData, HalfedgeData, ..., empty by default but
// still one byte each in their std::vector) is counted with `fallback` bytes per element.
static size_t prop_bytes(OpenMesh::BaseKernel::const_prop_iterator b,
                         OpenMesh::BaseKernel::const_prop_iterator e, size_t fallback, std::string& names) {
  size_t total = 0;
  for (; b != e; ++b) {
    if (*b == nullptr) continue;
    size_t es = (*b)->element_size();
    if (es == OpenMesh::IO::UnknownSize) es = fallback;
    total += es * (*b)->n_elements();
    if (!names.empty()) names += ",";
    names += (*b)->name() + ":" + std::to_string(es) + "B";
  }
  return total;
}

static void print_string(const std::string& s) {
  std::putchar('"');
  for (char c : s) {
    if (c == '"' || c == '\\') std::putchar('\\');
    std::putchar(c);
  }
  std::putchar('"');
}

int main(int argc, char** argv) {
  int repeats = 5;
  std::vector<std::string> paths;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--repeats") == 0 && i + 1 < argc) {
      repeats = std::max(1, std::atoi(argv[++i]));
    } else {
      paths.push_back(argv[i]);
    }
  }
  if (paths.empty()) {
    std::fprintf(stderr, "usage: %s [--repeats N] mesh.obj...\n", argv[0]);
    return 2;
  }

  std::printf("{\"tool\":\"openmesh\",\"version\":\"%d.%d\",\"repeats\":%d,\"memory_method\":",
              OM_GET_VER, OM_GET_MAJ, repeats);
  print_string("heap_bytes = mallinfo2 live-heap growth over the first load (vector slack included); "
               "rss_bytes = /proc/self/statm resident growth; computed_bytes = item sizes + property element sizes x counts (no slack)");
  std::printf(",\"meshes\":[");
  for (size_t k = 0; k < paths.size(); ++k) {
    const std::string& path = paths[k];
    // Memory: the first load, measured from a clean heap state (the previous mesh is destroyed).
    malloc_trim(0);
    size_t heap0 = live_heap(), rss0 = rss_bytes();
    Mesh* probe = new Mesh;
    if (!load(*probe, path)) {
      std::fprintf(stderr, "openmesh_foundation: cannot read %s\n", path.c_str());
      return 1;
    }
    size_t heap1 = live_heap(), rss1 = rss_bytes();
    size_t nv = probe->n_vertices(), ne = probe->n_edges(), nf = probe->n_faces();
    std::string vnames, hnames, enames, fnames, mnames;
    size_t props =
        prop_bytes(probe->vprops_begin(), probe->vprops_end(), sizeof(Mesh::VertexData), vnames) +
        prop_bytes(probe->hprops_begin(), probe->hprops_end(), sizeof(Mesh::HalfedgeData), hnames) +
        prop_bytes(probe->eprops_begin(), probe->eprops_end(), sizeof(Mesh::EdgeData), enames) +
        prop_bytes(probe->fprops_begin(), probe->fprops_end(), sizeof(Mesh::FaceData), fnames) +
        prop_bytes(probe->mprops_begin(), probe->mprops_end(), 0, mnames);
    size_t items = nv * sizeof(Mesh::Vertex) + ne * sizeof(Mesh::Edge) + nf * sizeof(Mesh::Face);
    size_t computed = items + props;

    // One-rings on this mesh (warm-up, then timed runs).
    long long checksum = 0;
    std::vector<double> ring_ms;
    for (int r = -1; r < repeats; ++r) {
      double t0 = now_ms();
      long long sum = 0;
      for (auto vh : probe->vertices())
        for (auto vv : probe->vv_range(vh)) sum += vv.idx();
      double t1 = now_ms();
      checksum = sum;
      if (r >= 0) ring_ms.push_back(t1 - t0);
    }
    delete probe;

    // Read timings: fresh mesh per run, destruction not timed.
    std::vector<double> read_ms;
    for (int r = -1; r < repeats; ++r) {
      Mesh* m = new Mesh;
      double t0 = now_ms();
      bool ok = load(*m, path);
      double t1 = now_ms();
      if (!ok) return 1;
      delete m;
      if (r >= 0) read_ms.push_back(t1 - t0);
    }

    std::printf("%s{\"path\":", k ? "," : "");
    print_string(path);
    std::printf(",\"vertices\":%zu,\"edges\":%zu,\"faces\":%zu", nv, ne, nf);
    std::printf(",\"read_ms\":%.4f,\"read_ms_all\":[", median(read_ms));
    for (size_t i = 0; i < read_ms.size(); ++i) std::printf("%s%.4f", i ? "," : "", read_ms[i]);
    std::printf("],\"one_rings_ms\":%.4f,\"one_rings_ms_all\":[", median(ring_ms));
    for (size_t i = 0; i < ring_ms.size(); ++i) std::printf("%s%.4f", i ? "," : "", ring_ms[i]);
    std::printf("],\"one_rings_checksum\":%lld", checksum);
    std::printf(",\"heap_bytes\":%zu,\"rss_bytes\":%zu,\"computed_bytes\":%zu,\"item_bytes\":%zu",
                heap1 - heap0, rss1 > rss0 ? rss1 - rss0 : 0, computed, items);
    std::printf(",\"sizeof\":{\"vertex\":%zu,\"edge\":%zu,\"face\":%zu,\"point\":%zu}", sizeof(Mesh::Vertex),
                sizeof(Mesh::Edge), sizeof(Mesh::Face), sizeof(Mesh::Point));
    std::printf(",\"properties\":{\"vertex\":");
    print_string(vnames);
    std::printf(",\"halfedge\":");
    print_string(hnames);
    std::printf(",\"edge\":");
    print_string(enames);
    std::printf(",\"face\":");
    print_string(fnames);
    std::printf(",\"mesh\":");
    print_string(mnames);
    std::printf("}}");
    std::fflush(stdout);
  }
  std::printf("]}\n");
  return 0;
}
