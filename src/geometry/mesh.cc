#include "geometry/mesh.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>
#include <string_view>

#include "util/error.h"
#include "util/file_util.h"

namespace stria {
namespace {

constexpr size_t kStlHeaderBytes = 80;
constexpr size_t kStlTriangleBytes = 50;  // 12 floats and a 16-bit attribute

// ---------------------------------------------------------------------------------------------------------------
// Text helpers.

std::string Lower(std::string text) {
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return text;
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; }

std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    const size_t start = i;
    while (i < line.size() && !IsSpace(line[i])) ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

// Walks the lines of a text buffer, counting them from 1.
class LineReader {
 public:
  LineReader(const std::string& text, size_t offset, int first_line_number)
      : text_(text), offset_(offset), line_number_(first_line_number - 1) {}

  bool Next(std::string_view* line) {
    if (offset_ >= text_.size()) return false;
    size_t end = text_.find('\n', offset_);
    if (end == std::string::npos) end = text_.size();
    *line = std::string_view(text_).substr(offset_, end - offset_);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    offset_ = end + 1;
    ++line_number_;
    return true;
  }
  int line_number() const { return line_number_; }
  size_t offset() const { return std::min(offset_, text_.size()); }

 private:
  const std::string& text_;
  size_t offset_;
  int line_number_;
};

// Parses a whole word as a number (out-of-range values become infinite and are caught by the finiteness check).
bool ParseDouble(std::string_view word, double* value) {
  if (word.empty()) return false;
  const std::string copy(word);
  char* end = nullptr;
  *value = std::strtod(copy.c_str(), &end);
  return end == copy.c_str() + copy.size();
}

bool ParseInteger(std::string_view word, int64_t* value) {
  if (word.empty()) return false;
  const std::string copy(word);
  char* end = nullptr;
  errno = 0;
  *value = std::strtoll(copy.c_str(), &end, 10);
  return end == copy.c_str() + copy.size() && errno != ERANGE;
}

std::string LineWhere(const std::string& path, int line_number) { return path + ":" + std::to_string(line_number); }

// ---------------------------------------------------------------------------------------------------------------
// Meshes from indexed triangles.

void CheckFiniteVertices(const std::string& path, const TriangleMesh& mesh) {
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    if (!mesh.vertices[i].allFinite()) {
      ThrowInputError(path, "vertex " + std::to_string(i) + " has a non-finite coordinate", "Repair the mesh");
    }
  }
}

void AddFan(const std::vector<int>& polygon, TriangleMesh* mesh) {
  for (size_t i = 1; i + 1 < polygon.size(); ++i) mesh->faces.emplace_back(polygon[0], polygon[i], polygon[i + 1]);
}

// ---------------------------------------------------------------------------------------------------------------
// PLY.

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };
enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // the item type for lists
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;  // lists only
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
  int header_line = 0;
};

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  size_t body_offset = 0;
  int body_first_line = 0;
};

bool ParsePlyType(std::string_view name, PlyType* type) {
  static const std::map<std::string, PlyType, std::less<>> kTypes = {
      {"char", PlyType::kInt8},      {"int8", PlyType::kInt8},       {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},    {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16},  {"uint16", PlyType::kUint16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},    {"uint", PlyType::kUint32},     {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32},  {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  const auto found = kTypes.find(name);
  if (found == kTypes.end()) return false;
  *type = found->second;
  return true;
}

size_t PlyTypeSize(PlyType type) {
  switch (type) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 0;
}

PlyHeader ParsePlyHeader(const std::string& path, const std::string& bytes) {
  LineReader reader(bytes, 0, 1);
  std::string_view line;
  if (!reader.Next(&line) || SplitWords(line) != std::vector<std::string_view>{"ply"}) {
    ThrowInputError(path, "not a PLY file (the first line is not 'ply')", "Check the file and its extension");
  }
  PlyHeader header;
  bool have_format = false;
  while (true) {
    if (!reader.Next(&line)) {
      ThrowInputError(path, "the PLY header has no end_header line", "The file is truncated or not a PLY file");
    }
    const std::vector<std::string_view> words = SplitWords(line);
    const std::string where = LineWhere(path, reader.line_number());
    if (words.empty() || words[0] == "comment" || words[0] == "obj_info") continue;
    if (words[0] == "end_header") break;
    if (words[0] == "format") {
      if (words.size() != 3) ThrowInputError(where, "malformed format line");
      if (words[1] == "ascii") {
        header.format = PlyFormat::kAscii;
      } else if (words[1] == "binary_little_endian") {
        header.format = PlyFormat::kBinaryLittleEndian;
      } else if (words[1] == "binary_big_endian") {
        header.format = PlyFormat::kBinaryBigEndian;
      } else {
        ThrowInputError(where, "unknown PLY format '" + std::string(words[1]) + "'");
      }
      have_format = true;
    } else if (words[0] == "element") {
      PlyElement element;
      if (words.size() != 3 || !ParseInteger(words[2], &element.count) || element.count < 0) {
        ThrowInputError(where, "malformed element line (expected 'element <name> <count>')");
      }
      element.name = std::string(words[1]);
      element.header_line = reader.line_number();
      header.elements.push_back(element);
    } else if (words[0] == "property") {
      if (header.elements.empty()) ThrowInputError(where, "property before any element");
      PlyProperty property;
      bool valid = false;
      if (words.size() == 5 && words[1] == "list") {
        property.is_list = true;
        property.name = std::string(words[4]);
        valid = ParsePlyType(words[2], &property.count_type) && ParsePlyType(words[3], &property.type);
      } else if (words.size() == 3) {
        property.name = std::string(words[2]);
        valid = ParsePlyType(words[1], &property.type);
      }
      if (!valid) ThrowInputError(where, "malformed property line '" + std::string(line) + "'");
      header.elements.back().properties.push_back(property);
    } else {
      ThrowInputError(where, "unknown PLY header keyword '" + std::string(words[0]) + "'");
    }
  }
  if (!have_format) ThrowInputError(path, "the PLY header has no format line");
  header.body_offset = reader.offset();
  header.body_first_line = reader.line_number() + 1;
  return header;
}

// Reads scalars of a binary PLY body in the file's byte order, whatever the host's.
class BinaryCursor {
 public:
  BinaryCursor(const std::string& bytes, size_t offset, bool big_endian)
      : bytes_(bytes), offset_(offset), big_endian_(big_endian) {}

  // False when the value would extend past the end of the file.
  bool Read(PlyType type, double* value) {
    const size_t size = PlyTypeSize(type);
    if (offset_ + size > bytes_.size()) return false;
    uint64_t bits = 0;
    for (size_t i = 0; i < size; ++i) {
      const uint64_t byte = static_cast<unsigned char>(bytes_[offset_ + (big_endian_ ? i : size - 1 - i)]);
      bits = (bits << 8) | byte;
    }
    offset_ += size;
    switch (type) {
      case PlyType::kInt8:
        *value = static_cast<int8_t>(static_cast<uint8_t>(bits));
        break;
      case PlyType::kUint8:
        *value = static_cast<uint8_t>(bits);
        break;
      case PlyType::kInt16:
        *value = static_cast<int16_t>(static_cast<uint16_t>(bits));
        break;
      case PlyType::kUint16:
        *value = static_cast<uint16_t>(bits);
        break;
      case PlyType::kInt32:
        *value = static_cast<int32_t>(static_cast<uint32_t>(bits));
        break;
      case PlyType::kUint32:
        *value = static_cast<uint32_t>(bits);
        break;
      case PlyType::kFloat32: {
        const uint32_t bits32 = static_cast<uint32_t>(bits);
        float number;
        std::memcpy(&number, &bits32, sizeof(number));
        *value = static_cast<double>(number);
        break;
      }
      case PlyType::kFloat64:
        std::memcpy(value, &bits, sizeof(*value));
        break;
    }
    return true;
  }

 private:
  const std::string& bytes_;
  size_t offset_;
  bool big_endian_;
};

// The values of one element instance: scalars in property order, list items in `lists` (one per list property).
struct PlyRecord {
  std::vector<double> scalars;
  std::vector<std::vector<double>> lists;
};

// Supplies element records from an ASCII or binary body; the error location names the line or the element.
class PlyBodyReader {
 public:
  PlyBodyReader(const std::string& path, const std::string& bytes, const PlyHeader& header)
      : path_(path),
        format_(header.format),
        lines_(bytes, header.body_offset, header.body_first_line),
        cursor_(bytes, header.body_offset, header.format == PlyFormat::kBinaryBigEndian) {}

  void Read(const PlyElement& element, int64_t index, PlyRecord* record) {
    record->scalars.clear();
    record->lists.resize(static_cast<size_t>(std::count_if(element.properties.begin(), element.properties.end(),
                                                           [](const PlyProperty& p) { return p.is_list; })));
    if (format_ == PlyFormat::kAscii) {
      ReadAscii(element, index, record);
    } else {
      ReadBinary(element, index, record);
    }
  }

 private:
  std::string ElementWhere(const PlyElement& element, int64_t index) const {
    return "element '" + element.name + "' " + std::to_string(index) + " of " + std::to_string(element.count);
  }

  void ReadAscii(const PlyElement& element, int64_t index, PlyRecord* record) {
    std::string_view line;
    std::vector<std::string_view> words;
    while (words.empty()) {
      if (!lines_.Next(&line)) {
        ThrowInputError(path_, "the file ends before " + ElementWhere(element, index), "The file is truncated");
      }
      words = SplitWords(line);
    }
    const std::string where = LineWhere(path_, lines_.line_number()) + " (" + ElementWhere(element, index) + ")";
    size_t next = 0;
    auto take = [&](double* value) {
      if (next >= words.size()) ThrowInputError(where, "too few values");
      if (!ParseDouble(words[next], value)) {
        ThrowInputError(where, "'" + std::string(words[next]) + "' is not a number");
      }
      ++next;
    };
    size_t list_index = 0;
    for (const PlyProperty& property : element.properties) {
      double value = 0;
      take(&value);
      if (!property.is_list) {
        record->scalars.push_back(value);
        continue;
      }
      if (value < 0 || value != std::floor(value)) ThrowInputError(where, "bad list length for " + property.name);
      std::vector<double>& items = record->lists[list_index++];
      items.resize(static_cast<size_t>(value));
      for (double& item : items) take(&item);
    }
    if (next != words.size()) ThrowInputError(where, "more values than the header declares");
  }

  void ReadBinary(const PlyElement& element, int64_t index, PlyRecord* record) {
    auto take = [&](PlyType type, double* value) {
      if (!cursor_.Read(type, value)) {
        ThrowInputError(path_, "the file ends inside " + ElementWhere(element, index), "The file is truncated");
      }
    };
    size_t list_index = 0;
    for (const PlyProperty& property : element.properties) {
      double value = 0;
      if (!property.is_list) {
        take(property.type, &value);
        record->scalars.push_back(value);
        continue;
      }
      take(property.count_type, &value);
      if (value < 0) ThrowInputError(path_, ElementWhere(element, index) + " has a negative list length");
      std::vector<double>& items = record->lists[list_index++];
      items.resize(static_cast<size_t>(value));
      for (double& item : items) take(property.type, &item);
    }
  }

  const std::string& path_;
  PlyFormat format_;
  LineReader lines_;
  BinaryCursor cursor_;
};

// Position of scalar property `name` among the element's scalars, or -1.
int ScalarIndex(const PlyElement& element, const std::string& name) {
  int scalar = 0;
  for (const PlyProperty& property : element.properties) {
    if (property.is_list) continue;
    if (property.name == name) return scalar;
    ++scalar;
  }
  return -1;
}

// Position of list property `name` among the element's lists, or -1.
int ListIndex(const PlyElement& element, const std::string& name) {
  int list = 0;
  for (const PlyProperty& property : element.properties) {
    if (!property.is_list) continue;
    if (property.name == name) return list;
    ++list;
  }
  return -1;
}

TriangleMesh ReadPly(const std::string& path) {
  const std::string bytes = ReadFile(path);
  const PlyHeader header = ParsePlyHeader(path, bytes);
  int64_t num_vertices = 0;
  for (const PlyElement& element : header.elements) {
    if (element.name == "vertex") num_vertices = element.count;
  }

  TriangleMesh mesh;
  PlyBodyReader body(path, bytes, header);
  PlyRecord record;
  std::vector<int> polygon;
  for (const PlyElement& element : header.elements) {
    const std::string header_where = LineWhere(path, element.header_line);
    if (element.name == "vertex") {
      const std::array<int, 3> xyz = {ScalarIndex(element, "x"), ScalarIndex(element, "y"), ScalarIndex(element, "z")};
      if (*std::min_element(xyz.begin(), xyz.end()) < 0) {
        ThrowInputError(header_where, "element 'vertex' lacks a scalar property x, y or z");
      }
      mesh.vertices.reserve(std::min(static_cast<size_t>(element.count), bytes.size()));
      for (int64_t i = 0; i < element.count; ++i) {
        body.Read(element, i, &record);
        mesh.vertices.emplace_back(record.scalars[static_cast<size_t>(xyz[0])],
                                   record.scalars[static_cast<size_t>(xyz[1])],
                                   record.scalars[static_cast<size_t>(xyz[2])]);
      }
    } else if (element.name == "face") {
      int indices = ListIndex(element, "vertex_indices");
      if (indices < 0) indices = ListIndex(element, "vertex_index");
      if (indices < 0) {
        ThrowInputError(header_where, "element 'face' has no list property vertex_indices or vertex_index");
      }
      mesh.faces.reserve(std::min(static_cast<size_t>(element.count), bytes.size()));
      for (int64_t i = 0; i < element.count; ++i) {
        body.Read(element, i, &record);
        const std::vector<double>& items = record.lists[static_cast<size_t>(indices)];
        const std::string face_where = "face " + std::to_string(i);
        if (items.size() < 3) {
          ThrowInputError(path, face_where + " has " + std::to_string(items.size()) + " vertices; a face needs 3");
        }
        polygon.clear();
        for (const double item : items) {
          if (!(item >= 0 && item < static_cast<double>(num_vertices)) || item != std::floor(item)) {
            std::ostringstream index_text;
            index_text << item;
            ThrowInputError(path, face_where + " refers to vertex " + index_text.str() + ", but there are " +
                                      std::to_string(num_vertices) + " vertices");
          }
          polygon.push_back(static_cast<int>(item));
        }
        AddFan(polygon, &mesh);
      }
    } else {
      for (int64_t i = 0; i < element.count; ++i) body.Read(element, i, &record);
    }
  }
  CheckFiniteVertices(path, mesh);
  return mesh;
}

// ---------------------------------------------------------------------------------------------------------------
// OBJ.

// Resolves one OBJ face corner ("7", "7/2", "7/2/5", "7//5", "-1") to a 0-based vertex index.
int ObjVertexIndex(std::string_view corner, size_t num_vertices, const std::string& where) {
  const std::string_view index_text = corner.substr(0, corner.find('/'));
  int64_t index = 0;
  if (!ParseInteger(index_text, &index) || index == 0) {
    ThrowInputError(where, "bad face vertex '" + std::string(corner) + "'", "OBJ indices start at 1");
  }
  const int64_t resolved = index > 0 ? index - 1 : static_cast<int64_t>(num_vertices) + index;
  if (resolved < 0 || resolved >= static_cast<int64_t>(num_vertices)) {
    ThrowInputError(where, "face vertex " + std::to_string(index) +
                               " is out of range: " + std::to_string(num_vertices) + " vertices are defined so far");
  }
  return static_cast<int>(resolved);
}

TriangleMesh ReadObj(const std::string& path) {
  const std::string text = ReadFile(path);
  LineReader reader(text, 0, 1);
  TriangleMesh mesh;
  std::string_view line;
  std::vector<int> polygon;
  while (reader.Next(&line)) {
    const std::vector<std::string_view> words = SplitWords(line);
    if (words.empty()) continue;
    if (words[0] == "v") {
      Eigen::Vector3d vertex;
      if (words.size() < 4 || !ParseDouble(words[1], &vertex.x()) || !ParseDouble(words[2], &vertex.y()) ||
          !ParseDouble(words[3], &vertex.z())) {
        ThrowInputError(LineWhere(path, reader.line_number()), "malformed vertex line (expected 'v x y z')");
      }
      mesh.vertices.push_back(vertex);
    } else if (words[0] == "f") {
      const std::string where = LineWhere(path, reader.line_number());
      if (words.size() < 4) ThrowInputError(where, "a face needs at least 3 vertices");
      polygon.clear();
      for (size_t i = 1; i < words.size(); ++i)
        polygon.push_back(ObjVertexIndex(words[i], mesh.vertices.size(), where));
      AddFan(polygon, &mesh);
    }
  }
  CheckFiniteVertices(path, mesh);
  return mesh;
}

// ---------------------------------------------------------------------------------------------------------------
// STL.

// Builds an indexed mesh from a triangle soup, merging vertices with identical coordinates.
class VertexMerger {
 public:
  explicit VertexMerger(TriangleMesh* mesh) : mesh_(mesh) {}
  int Add(const Eigen::Vector3d& vertex) {
    // + 0.0 maps -0.0 to 0.0 so that both merge.
    const std::array<double, 3> key = {vertex.x() + 0.0, vertex.y() + 0.0, vertex.z() + 0.0};
    const auto [position, inserted] = indices_.emplace(key, static_cast<int>(mesh_->vertices.size()));
    if (inserted) mesh_->vertices.push_back(vertex);
    return position->second;
  }

 private:
  TriangleMesh* mesh_;
  std::map<std::array<double, 3>, int> indices_;
};

float LittleEndianFloat(const std::string& bytes, size_t offset) {
  uint32_t bits = 0;
  for (size_t i = 0; i < 4; ++i)
    bits |= static_cast<uint32_t>(static_cast<unsigned char>(bytes[offset + i])) << (8 * i);
  float value;
  std::memcpy(&value, &bits, sizeof(value));
  return value;
}

TriangleMesh ReadBinaryStl(const std::string& path, const std::string& bytes, uint32_t num_triangles) {
  TriangleMesh mesh;
  VertexMerger merger(&mesh);
  mesh.faces.reserve(num_triangles);
  for (uint32_t t = 0; t < num_triangles; ++t) {
    const size_t base = kStlHeaderBytes + 4 + t * kStlTriangleBytes + 12;  // after the normal
    std::array<int, 3> corner;
    for (size_t k = 0; k < 3; ++k) {
      const size_t offset = base + 12 * k;
      const Eigen::Vector3d vertex(static_cast<double>(LittleEndianFloat(bytes, offset)),
                                   static_cast<double>(LittleEndianFloat(bytes, offset + 4)),
                                   static_cast<double>(LittleEndianFloat(bytes, offset + 8)));
      if (!vertex.allFinite()) {
        ThrowInputError(path, "triangle " + std::to_string(t) + " has a non-finite coordinate", "Repair the mesh");
      }
      corner[k] = merger.Add(vertex);
    }
    mesh.faces.emplace_back(corner[0], corner[1], corner[2]);
  }
  return mesh;
}

TriangleMesh ReadAsciiStl(const std::string& path, const std::string& text) {
  TriangleMesh mesh;
  VertexMerger merger(&mesh);
  LineReader reader(text, 0, 1);
  std::string_view line;
  std::vector<int> loop;
  bool in_loop = false;
  while (reader.Next(&line)) {
    const std::vector<std::string_view> words = SplitWords(line);
    if (words.empty()) continue;
    const std::string where = LineWhere(path, reader.line_number());
    const std::string keyword = Lower(std::string(words[0]));
    if (keyword == "vertex") {
      Eigen::Vector3d vertex;
      if (!in_loop) ThrowInputError(where, "vertex outside 'outer loop'");
      if (words.size() != 4 || !ParseDouble(words[1], &vertex.x()) || !ParseDouble(words[2], &vertex.y()) ||
          !ParseDouble(words[3], &vertex.z()) || !vertex.allFinite()) {
        ThrowInputError(where, "malformed vertex line (expected 'vertex x y z')");
      }
      loop.push_back(merger.Add(vertex));
    } else if (keyword == "outer") {
      in_loop = true;
      loop.clear();
    } else if (keyword == "endloop") {
      if (!in_loop || loop.size() != 3) {
        ThrowInputError(where, "a facet has " + std::to_string(loop.size()) + " vertices; STL facets have 3");
      }
      mesh.faces.emplace_back(loop[0], loop[1], loop[2]);
      in_loop = false;
    } else if (keyword != "solid" && keyword != "facet" && keyword != "endfacet" && keyword != "endsolid") {
      ThrowInputError(where, "unexpected '" + std::string(words[0]) + "' in an ASCII STL file");
    }
  }
  if (in_loop) ThrowInputError(path, "the file ends inside a facet", "The file is truncated");
  return mesh;
}

TriangleMesh ReadStl(const std::string& path) {
  const std::string bytes = ReadFile(path);
  if (bytes.size() >= kStlHeaderBytes + 4) {
    uint32_t num_triangles = 0;
    for (size_t i = 0; i < 4; ++i) {
      num_triangles |= static_cast<uint32_t>(static_cast<unsigned char>(bytes[kStlHeaderBytes + i])) << (8 * i);
    }
    const uint64_t expected = kStlHeaderBytes + 4 + uint64_t{num_triangles} * kStlTriangleBytes;
    if (bytes.size() == expected) return ReadBinaryStl(path, bytes, num_triangles);
    // Binary files may start with "solid" too; an ASCII file also has facets.
    const size_t first = bytes.find_first_not_of(" \t\r\n");
    const bool looks_ascii = first != std::string::npos && Lower(bytes.substr(first, 5)) == "solid" &&
                             (bytes.find("facet") != std::string::npos || bytes.find("endsolid") != std::string::npos);
    if (!looks_ascii) {
      ThrowInputError(path,
                      "binary STL declares " + std::to_string(num_triangles) + " triangles (" +
                          std::to_string(expected) + " bytes) but the file has " + std::to_string(bytes.size()) +
                          " bytes",
                      "The file is truncated or not an STL file");
    }
  } else {
    const size_t first = bytes.find_first_not_of(" \t\r\n");
    if (first == std::string::npos || Lower(bytes.substr(first, 5)) != "solid") {
      ThrowInputError(path, "not an STL file (too short for binary STL, and it does not start with 'solid')");
    }
  }
  return ReadAsciiStl(path, bytes);
}

// ---------------------------------------------------------------------------------------------------------------
// Writing.

void AppendLittleEndian(uint32_t bits, size_t size, std::string* out) {
  for (size_t i = 0; i < size; ++i) out->push_back(static_cast<char>((bits >> (8 * i)) & 0xffu));
}

void AppendFloat(double value, std::string* out) {
  const float number = static_cast<float>(value);
  uint32_t bits;
  std::memcpy(&bits, &number, sizeof(bits));
  AppendLittleEndian(bits, 4, out);
}

}  // namespace

void TriangleMesh::Bounds(Eigen::Vector3d* min_corner, Eigen::Vector3d* max_corner) const {
  STRIA_CHECK(min_corner != nullptr && max_corner != nullptr);
  if (vertices.empty()) {
    min_corner->setZero();
    max_corner->setZero();
    return;
  }
  *min_corner = vertices.front();
  *max_corner = vertices.front();
  for (const Eigen::Vector3d& vertex : vertices) {
    *min_corner = min_corner->cwiseMin(vertex);
    *max_corner = max_corner->cwiseMax(vertex);
  }
}

void TriangleMesh::Transform(const Rigid3d& b_from_a) {
  for (Eigen::Vector3d& vertex : vertices) vertex = b_from_a * vertex;
}

void TriangleMesh::Scale(double factor) {
  for (Eigen::Vector3d& vertex : vertices) vertex *= factor;
}

void TriangleMesh::Append(const TriangleMesh& other) {
  const int shift = static_cast<int>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  faces.reserve(faces.size() + other.faces.size());
  for (const Eigen::Vector3i& face : other.faces) faces.push_back(face + Eigen::Vector3i::Constant(shift));
}

TriangleMesh ReadMesh(const std::string& path) {
  const std::string extension = Lower(std::filesystem::path(path).extension().string());
  if (extension == ".ply") return ReadPly(path);
  if (extension == ".obj") return ReadObj(path);
  if (extension == ".stl") return ReadStl(path);
  ThrowInputError(path, "unknown mesh format '" + extension + "'", "Use a .ply, .obj or .stl file");
}

void WriteMeshPly(const std::string& path, const TriangleMesh& mesh) {
  const int num_vertices = static_cast<int>(mesh.vertices.size());
  std::string bytes = "ply\nformat binary_little_endian 1.0\ncomment written by stria\nelement vertex " +
                      std::to_string(mesh.vertices.size()) +
                      "\nproperty float x\nproperty float y\nproperty float z\nelement face " +
                      std::to_string(mesh.faces.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  bytes.reserve(bytes.size() + mesh.vertices.size() * 12 + mesh.faces.size() * 13);
  for (const Eigen::Vector3d& vertex : mesh.vertices) {
    for (int k = 0; k < 3; ++k) AppendFloat(vertex(k), &bytes);
  }
  for (const Eigen::Vector3i& face : mesh.faces) {
    bytes.push_back(3);
    for (int k = 0; k < 3; ++k) {
      STRIA_CHECK(face(k) >= 0 && face(k) < num_vertices) << "face index " << face(k) << " of " << num_vertices;
      AppendLittleEndian(static_cast<uint32_t>(face(k)), 4, &bytes);
    }
  }
  WriteFileAtomic(path, bytes);
}

}  // namespace stria
