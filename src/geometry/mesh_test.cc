#include "geometry/mesh.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "util/error.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

using testing::HasSubstr;

// A cube of side 20 mm centred at (1, 2, 3): vertex i has bit 0 = +x, bit 1 = +y, bit 2 = +z. Its faces as quads,
// counter-clockwise seen from outside (checked below by OutwardFacing).
const Eigen::Vector3d kCubeCentre(1, 2, 3);
constexpr double kHalfSide = 10;
const std::array<std::array<int, 4>, 6> kCubeQuads = {
    {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}}};

std::vector<Eigen::Vector3d> CubeVertices() {
  std::vector<Eigen::Vector3d> vertices;
  for (int i = 0; i < 8; ++i) {
    vertices.push_back(kCubeCentre + kHalfSide * Eigen::Vector3d((i & 1) ? 1 : -1, (i & 2) ? 1 : -1, (i & 4) ? 1 : -1));
  }
  return vertices;
}

TriangleMesh Cube() {
  TriangleMesh mesh;
  mesh.vertices = CubeVertices();
  for (const auto& quad : kCubeQuads) {
    mesh.faces.emplace_back(quad[0], quad[1], quad[2]);
    mesh.faces.emplace_back(quad[0], quad[2], quad[3]);
  }
  return mesh;
}

using Triangle = std::array<std::array<double, 3>, 3>;

// The mesh's triangles by coordinates, each rotated to start at its smallest corner (orientation kept), sorted:
// equal soups mean the same surface with the same orientation, whatever the vertex numbering.
std::vector<Triangle> TriangleSoup(const TriangleMesh& mesh) {
  std::vector<Triangle> soup;
  for (const Eigen::Vector3i& face : mesh.faces) {
    Triangle triangle;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& v = mesh.vertices.at(static_cast<size_t>(face(k)));
      triangle[static_cast<size_t>(k)] = {v.x(), v.y(), v.z()};
    }
    std::rotate(triangle.begin(), std::min_element(triangle.begin(), triangle.end()), triangle.end());
    soup.push_back(triangle);
  }
  std::sort(soup.begin(), soup.end());
  return soup;
}

bool OutwardFacing(const TriangleMesh& mesh, const Eigen::Vector3i& face) {
  const Eigen::Vector3d& a = mesh.vertices[static_cast<size_t>(face(0))];
  const Eigen::Vector3d& b = mesh.vertices[static_cast<size_t>(face(1))];
  const Eigen::Vector3d& c = mesh.vertices[static_cast<size_t>(face(2))];
  return (b - a).cross(c - a).dot((a + b + c) / 3 - kCubeCentre) > 0;
}

void ExpectCube(const TriangleMesh& mesh, bool same_numbering) {
  EXPECT_EQ(mesh.vertices.size(), 8u);
  ASSERT_EQ(mesh.faces.size(), 12u);
  EXPECT_EQ(TriangleSoup(mesh), TriangleSoup(Cube()));
  if (same_numbering) {
    EXPECT_EQ(mesh.vertices, CubeVertices());
    EXPECT_EQ(mesh.faces, Cube().faces);
  }
}

// Binary writers with an explicit byte order, independent of the host's.
bool HostIsLittleEndian() {
  const uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

template <typename T>
void Put(T value, bool big_endian, std::string* out) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if (big_endian == HostIsLittleEndian()) std::reverse(bytes, bytes + sizeof(T));
  out->append(bytes, sizeof(T));
}

void WriteBytes(const std::string& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

std::string InputErrorMessage(const std::function<void()>& action) {
  try {
    action();
  } catch (const InputError& error) {
    return error.what();
  }
  ADD_FAILURE() << "no InputError";
  return {};
}

TEST(CubeFixture, QuadsFaceOutwards) {
  const TriangleMesh cube = Cube();
  for (const Eigen::Vector3i& face : cube.faces) EXPECT_TRUE(OutwardFacing(cube, face)) << face.transpose();
}

// ---------------------------------------------------------------------------------------------------------------
// PLY

TEST(ReadMeshPly, AsciiWithExtraPropertiesElementsAndQuads) {
  const std::string path = MakeTestFolder() + "/cube.ply";
  std::string text =
      "ply\r\nformat ascii 1.0\r\ncomment a cube\r\nobj_info test\r\n"
      "element vertex 8\r\nproperty double x\r\nproperty float nx\r\nproperty double y\r\nproperty double z\r\n"
      "property uchar red\r\n"
      "element edge 2\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
      "element face 6\r\nproperty uchar flags\r\nproperty list uchar int vertex_indices\r\n"
      "property list uchar float texcoord\r\n"
      "end_header\r\n";
  for (const Eigen::Vector3d& v : CubeVertices()) {
    text += std::to_string(v.x()) + " 0.5 " + std::to_string(v.y()) + " " + std::to_string(v.z()) + " 255\r\n";
  }
  text += "0 1\r\n\r\n2 3\r\n";
  for (const auto& quad : kCubeQuads) {
    text += "7 4 " + std::to_string(quad[0]) + " " + std::to_string(quad[1]) + " " + std::to_string(quad[2]) + " " +
            std::to_string(quad[3]) + " 2 0.25 0.75\r\n";
  }
  WriteBytes(path, text);
  ExpectCube(ReadMesh(path), true);
}

TEST(ReadMeshPly, BinaryLittleEndianWithListInVertexAndTrailingElement) {
  const std::string path = MakeTestFolder() + "/cube.ply";
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\n"
      "element vertex 8\nproperty float x\nproperty uchar red\nproperty float y\nproperty float z\n"
      "property list uchar float texcoord\n"
      "element face 12\nproperty list int uint vertex_index\n"
      "element material 1\nproperty list ushort char name\nend_header\n";
  for (const Eigen::Vector3d& v : CubeVertices()) {
    Put(static_cast<float>(v.x()), false, &bytes);
    Put<uint8_t>(200, false, &bytes);
    Put(static_cast<float>(v.y()), false, &bytes);
    Put(static_cast<float>(v.z()), false, &bytes);
    Put<uint8_t>(2, false, &bytes);
    Put(0.5f, false, &bytes);
    Put(0.25f, false, &bytes);
  }
  for (const Eigen::Vector3i& face : Cube().faces) {
    Put<int32_t>(3, false, &bytes);
    for (int k = 0; k < 3; ++k) Put(static_cast<uint32_t>(face(k)), false, &bytes);
  }
  Put<uint16_t>(3, false, &bytes);
  bytes += "abc";
  WriteBytes(path, bytes);
  ExpectCube(ReadMesh(path), true);
}

TEST(ReadMeshPly, BinaryBigEndianDoublesAndQuads) {
  const std::string path = MakeTestFolder() + "/cube.PLY";
  std::string bytes =
      "ply\nformat binary_big_endian 1.0\n"
      "element vertex 8\nproperty int16 id\nproperty float64 x\nproperty float64 y\nproperty float64 z\n"
      "element face 6\nproperty list uint16 int16 vertex_indices\nproperty uint8 flags\nend_header\n";
  int16_t id = -3;
  for (const Eigen::Vector3d& v : CubeVertices()) {
    Put(id++, true, &bytes);
    Put(v.x(), true, &bytes);
    Put(v.y(), true, &bytes);
    Put(v.z(), true, &bytes);
  }
  for (const auto& quad : kCubeQuads) {
    Put<uint16_t>(4, true, &bytes);
    for (const int index : quad) Put(static_cast<int16_t>(index), true, &bytes);
    Put<uint8_t>(1, true, &bytes);
  }
  WriteBytes(path, bytes);
  ExpectCube(ReadMesh(path), true);
}

TEST(WriteMeshPly, RoundTripsAndHasTheDocumentedLayout) {
  const std::string path = MakeTestFolder() + "/cube.ply";
  WriteMeshPly(path, Cube());
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  ExpectCube(ReadMesh(path), true);
  const std::string bytes = ReadFile(path);
  const std::string header_end = "end_header\n";
  const size_t body = bytes.find(header_end) + header_end.size();
  const std::string header = bytes.substr(0, body);
  EXPECT_THAT(header, HasSubstr("format binary_little_endian 1.0\n"));
  EXPECT_THAT(header, HasSubstr("element vertex 8\nproperty float x\nproperty float y\nproperty float z\n"));
  EXPECT_THAT(header, HasSubstr("element face 12\nproperty list uchar int vertex_indices\n"));
  EXPECT_EQ(bytes.size() - body, 8 * 12 + 12 * (1 + 12));
  // The first vertex, little-endian float: x = 1 - 10 = -9.
  std::string expected_x;
  Put(-9.0f, false, &expected_x);
  EXPECT_EQ(bytes.substr(body, 4), expected_x);
}

TEST(WriteMeshPly, FloatPrecisionAndEmptyMesh) {
  const std::string folder = MakeTestFolder();
  TriangleMesh mesh;
  mesh.vertices = {{0.1, -2.2, 333.3}, {1e-3, 2, 3}, {4, 5, 6}};
  mesh.faces = {{0, 1, 2}};
  WriteMeshPly(folder + "/tri.ply", mesh);
  const TriangleMesh read = ReadMesh(folder + "/tri.ply");
  ASSERT_EQ(read.vertices.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(read.vertices[i](k), static_cast<double>(static_cast<float>(mesh.vertices[i](k))));
    }
  }
  EXPECT_EQ(read.faces, mesh.faces);
  WriteMeshPly(folder + "/empty.ply", TriangleMesh());
  const TriangleMesh empty = ReadMesh(folder + "/empty.ply");
  EXPECT_TRUE(empty.vertices.empty());
  EXPECT_TRUE(empty.faces.empty());
}

TEST(ReadMeshPly, MalformedFilesNameTheFileAndWhere) {
  const std::string folder = MakeTestFolder();
  const std::string good = folder + "/good.ply";
  WriteMeshPly(good, Cube());
  const std::string bytes = ReadFile(good);

  const std::string truncated_faces = folder + "/truncated_faces.ply";
  WriteBytes(truncated_faces, bytes.substr(0, bytes.size() - 5));
  std::string message = InputErrorMessage([&] { ReadMesh(truncated_faces); });
  EXPECT_THAT(message, HasSubstr(truncated_faces));
  EXPECT_THAT(message, HasSubstr("element 'face' 11 of 12"));
  EXPECT_THAT(message, HasSubstr("truncated"));

  const std::string truncated_vertices = folder + "/truncated_vertices.ply";
  WriteBytes(truncated_vertices, bytes.substr(0, bytes.find("end_header\n") + 11 + 30));
  message = InputErrorMessage([&] { ReadMesh(truncated_vertices); });
  EXPECT_THAT(message, HasSubstr(truncated_vertices));
  EXPECT_THAT(message, HasSubstr("element 'vertex' 2 of 8"));

  const std::string no_end = folder + "/no_end.ply";
  WriteBytes(no_end, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(no_end); }), HasSubstr("end_header"));

  const std::string not_ply = folder + "/not.ply";
  WriteBytes(not_ply, "solid cube\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(not_ply); }), HasSubstr(not_ply));

  const std::string bad_number = folder + "/bad_number.ply";
  WriteBytes(bad_number,
             "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
             "end_header\n0 0 0\n1 x 0\n");
  message = InputErrorMessage([&] { ReadMesh(bad_number); });
  EXPECT_THAT(message, HasSubstr(bad_number + ":9"));
  EXPECT_THAT(message, HasSubstr("element 'vertex' 1 of 2"));
  EXPECT_THAT(message, HasSubstr("'x' is not a number"));

  const std::string bad_index = folder + "/bad_index.ply";
  WriteBytes(bad_index,
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  message = InputErrorMessage([&] { ReadMesh(bad_index); });
  EXPECT_THAT(message, HasSubstr(bad_index));
  EXPECT_THAT(message, HasSubstr("face 0 refers to vertex 3"));

  const std::string no_xyz = folder + "/no_xyz.ply";
  WriteBytes(no_xyz, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(no_xyz); }), HasSubstr(no_xyz + ":3"));

  const std::string bad_type = folder + "/bad_type.ply";
  WriteBytes(bad_type, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(bad_type); }), HasSubstr(bad_type + ":4"));
}

// ---------------------------------------------------------------------------------------------------------------
// OBJ

TEST(ReadMeshObj, AllIndexFormsNegativeIndicesAndQuads) {
  const std::string path = MakeTestFolder() + "/cube.obj";
  std::string text = "# a cube\nmtllib cube.mtl\no cube\n";
  for (const Eigen::Vector3d& v : CubeVertices()) {
    text += "v " + std::to_string(v.x()) + " " + std::to_string(v.y()) + " " + std::to_string(v.z()) + "\n";
  }
  text += "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\n\ng faces\nusemtl white\ns off\n";
  // Quads in turn as v, v/vt, v/vt/vn, v//vn, negative, and mixed forms.
  const auto& q = kCubeQuads;
  auto index = [](int i) { return std::to_string(i + 1); };
  auto negative = [](int i) { return std::to_string(i - 8); };
  text += "f " + index(q[0][0]) + " " + index(q[0][1]) + " " + index(q[0][2]) + " " + index(q[0][3]) + "\n";
  text += "f " + index(q[1][0]) + "/1 " + index(q[1][1]) + "/2 " + index(q[1][2]) + "/3 " + index(q[1][3]) + "/4\n";
  text +=
      "f " + index(q[2][0]) + "/1/1 " + index(q[2][1]) + "/2/1 " + index(q[2][2]) + "/3/1 " + index(q[2][3]) + "/4/1\n";
  text +=
      "f " + index(q[3][0]) + "//1 " + index(q[3][1]) + "//1 " + index(q[3][2]) + "//1 " + index(q[3][3]) + "//1\r\n";
  text += "f " + negative(q[4][0]) + " " + negative(q[4][1]) + " " + negative(q[4][2]) + " " + negative(q[4][3]) + "\n";
  text += "f\t" + negative(q[5][0]) + "/-1/-1  " + index(q[5][1]) + "//1 " + negative(q[5][2]) + "/2 " +
          index(q[5][3]) + "   \n";
  WriteBytes(path, text);
  ExpectCube(ReadMesh(path), true);
}

TEST(ReadMeshObj, PolygonsAreFanned) {
  const std::string path = MakeTestFolder() + "/hexagon.obj";
  WriteBytes(path, "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 2 0\nv -1 1 0\nf 1 2 3 4 5 6\n");
  const TriangleMesh mesh = ReadMesh(path);
  ASSERT_EQ(mesh.faces.size(), 4u);
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.faces[3], Eigen::Vector3i(0, 4, 5));
}

TEST(ReadMeshObj, BadLinesNameTheFileAndLine) {
  const std::string folder = MakeTestFolder();
  const std::string out_of_range = folder + "/out_of_range.obj";
  WriteBytes(out_of_range, "# three vertices\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  std::string message = InputErrorMessage([&] { ReadMesh(out_of_range); });
  EXPECT_THAT(message, HasSubstr(out_of_range + ":5"));
  EXPECT_THAT(message, HasSubstr("out of range"));

  const std::string zero = folder + "/zero.obj";
  WriteBytes(zero, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(zero); }), HasSubstr(zero + ":4"));

  const std::string negative = folder + "/negative.obj";
  WriteBytes(negative, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(negative); }), HasSubstr(negative + ":4"));

  const std::string bad_vertex = folder + "/bad_vertex.obj";
  WriteBytes(bad_vertex, "v 0 0 0\nv 1 zero 0\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(bad_vertex); }), HasSubstr(bad_vertex + ":2"));

  const std::string two_corners = folder + "/two_corners.obj";
  WriteBytes(two_corners, "v 0 0 0\nv 1 0 0\nf 1 2\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(two_corners); }), HasSubstr(two_corners + ":3"));
}

TEST(ReadMeshObj, DebianBunnyLoads) {
  const std::string path = "/usr/share/glmark2/models/bunny.obj";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is absent (Debian package glmark2-data)";
  const TriangleMesh mesh = ReadMesh(path);
  Eigen::Vector3d min_corner, max_corner;
  mesh.Bounds(&min_corner, &max_corner);
  std::printf("bunny: %zu vertices, %zu faces, bounds (%.3f %.3f %.3f) .. (%.3f %.3f %.3f)\n", mesh.vertices.size(),
              mesh.faces.size(), min_corner.x(), min_corner.y(), min_corner.z(), max_corner.x(), max_corner.y(),
              max_corner.z());
  // A scanned bunny: tens of thousands of vertices, about two triangles per vertex (Euler: F ≈ 2V for a closed
  // surface), every index valid, a box of similar extent on every axis.
  EXPECT_GT(mesh.vertices.size(), 10000u);
  const double faces_per_vertex = static_cast<double>(mesh.faces.size()) / static_cast<double>(mesh.vertices.size());
  EXPECT_GT(faces_per_vertex, 1.9);
  EXPECT_LT(faces_per_vertex, 2.1);
  for (const Eigen::Vector3i& face : mesh.faces) {
    ASSERT_GE(face.minCoeff(), 0);
    ASSERT_LT(face.maxCoeff(), static_cast<int>(mesh.vertices.size()));
  }
  const Eigen::Vector3d extent = max_corner - min_corner;
  EXPECT_GT(extent.minCoeff(), 0.3 * extent.maxCoeff());
}

// ---------------------------------------------------------------------------------------------------------------
// STL

std::string AsciiStl(const TriangleMesh& mesh) {
  std::string text = "solid cube\n";
  for (const Eigen::Vector3i& face : mesh.faces) {
    text += "  facet normal 0 0 0\n    outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& v = mesh.vertices[static_cast<size_t>(face(k))];
      text +=
          "      vertex " + std::to_string(v.x()) + " " + std::to_string(v.y()) + " " + std::to_string(v.z()) + "\n";
    }
    text += "    endloop\n  endfacet\n";
  }
  return text + "endsolid cube\n";
}

std::string BinaryStl(const TriangleMesh& mesh) {
  std::string bytes = "solid but binary";  // binary files may start with "solid" too
  bytes.resize(80, ' ');
  Put(static_cast<uint32_t>(mesh.faces.size()), false, &bytes);
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int k = 0; k < 3; ++k) Put(0.0f, false, &bytes);
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& v = mesh.vertices[static_cast<size_t>(face(k))];
      for (int c = 0; c < 3; ++c) Put(static_cast<float>(v(c)), false, &bytes);
    }
    Put<uint16_t>(0, false, &bytes);
  }
  return bytes;
}

TEST(ReadMeshStl, AsciiMergesVertices) {
  const std::string path = MakeTestFolder() + "/cube.stl";
  WriteBytes(path, AsciiStl(Cube()));
  ExpectCube(ReadMesh(path), false);
}

TEST(ReadMeshStl, BinaryMergesVertices) {
  const std::string path = MakeTestFolder() + "/cube.stl";
  const std::string bytes = BinaryStl(Cube());
  ASSERT_EQ(bytes.size(), 84u + 12u * 50u);
  WriteBytes(path, bytes);
  ExpectCube(ReadMesh(path), false);
}

TEST(ReadMeshStl, MalformedFilesNameTheFile) {
  const std::string folder = MakeTestFolder();
  const std::string truncated = folder + "/truncated.stl";
  std::string bytes = BinaryStl(Cube());
  bytes.replace(0, 5, "CUBE!");
  WriteBytes(truncated, bytes.substr(0, bytes.size() - 7));
  std::string message = InputErrorMessage([&] { ReadMesh(truncated); });
  EXPECT_THAT(message, HasSubstr(truncated));
  EXPECT_THAT(message, HasSubstr("12 triangles"));
  // Truncated and starting with "solid": still reported as a truncated binary file, not as bad ASCII.
  const std::string truncated_solid = folder + "/truncated_solid.stl";
  WriteBytes(truncated_solid, BinaryStl(Cube()).substr(0, 300));
  message = InputErrorMessage([&] { ReadMesh(truncated_solid); });
  EXPECT_THAT(message, HasSubstr(truncated_solid));
  EXPECT_THAT(message, HasSubstr("binary STL declares 12 triangles"));

  const std::string four = folder + "/four.stl";
  WriteBytes(four,
             "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\n"
             "endloop\nendfacet\nendsolid x\n");
  message = InputErrorMessage([&] { ReadMesh(four); });
  EXPECT_THAT(message, HasSubstr(four + ":8"));
  EXPECT_THAT(message, HasSubstr("4 vertices"));

  const std::string unfinished = folder + "/unfinished.stl";
  WriteBytes(unfinished, "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(unfinished); }), HasSubstr("truncated"));

  const std::string tiny = folder + "/tiny.stl";
  WriteBytes(tiny, "hello");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(tiny); }), HasSubstr(tiny));
}

TEST(ReadMesh, UnknownExtensionAndMissingFile) {
  const std::string folder = MakeTestFolder();
  const std::string off = folder + "/cube.off";
  WriteBytes(off, "OFF\n");
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(off); }), HasSubstr("unknown mesh format '.off'"));
  const std::string missing = folder + "/missing.ply";
  EXPECT_THAT(InputErrorMessage([&] { ReadMesh(missing); }), HasSubstr(missing));
}

// ---------------------------------------------------------------------------------------------------------------
// TriangleMesh operations

TEST(TriangleMeshTest, Bounds) {
  Eigen::Vector3d min_corner(5, 5, 5), max_corner(5, 5, 5);
  TriangleMesh().Bounds(&min_corner, &max_corner);
  EXPECT_EQ(min_corner, Eigen::Vector3d::Zero());
  EXPECT_EQ(max_corner, Eigen::Vector3d::Zero());
  Cube().Bounds(&min_corner, &max_corner);
  EXPECT_EQ(min_corner, Eigen::Vector3d(-9, -8, -7));
  EXPECT_EQ(max_corner, Eigen::Vector3d(11, 12, 13));
}

TEST(TriangleMeshTest, TransformScaleAndAppend) {
  TriangleMesh mesh = Cube();
  const Rigid3d b_from_a(AxisAngle(Eigen::Vector3d(0, 0, 1), 3.14159265358979323846 / 2), Eigen::Vector3d(100, 0, 0));
  mesh.Transform(b_from_a);
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d a = CubeVertices()[i];
    EXPECT_LT((mesh.vertices[i] - Eigen::Vector3d(100 - a.y(), a.x(), a.z())).norm(), 1e-12);
  }
  EXPECT_EQ(mesh.faces, Cube().faces);

  mesh = Cube();
  mesh.Scale(0.5);
  EXPECT_EQ(mesh.vertices[7], 0.5 * (kCubeCentre + Eigen::Vector3d(10, 10, 10)));

  TriangleMesh combined = Cube();
  TriangleMesh shifted = Cube();
  shifted.Transform(Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(50, 0, 0)));
  combined.Append(shifted);
  ASSERT_EQ(combined.vertices.size(), 16u);
  ASSERT_EQ(combined.faces.size(), 24u);
  EXPECT_EQ(combined.faces[12], Cube().faces[0] + Eigen::Vector3i::Constant(8));
  EXPECT_EQ(combined.vertices[8 + 3], shifted.vertices[3]);
  // Appending keeps each part's surface: the second half describes the shifted cube.
  TriangleMesh second;
  second.vertices = combined.vertices;
  second.faces.assign(combined.faces.begin() + 12, combined.faces.end());
  EXPECT_EQ(TriangleSoup(second), TriangleSoup(shifted));
}

}  // namespace
}  // namespace stria
