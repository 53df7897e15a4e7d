// A small JSON writer for reports: objects of numbers, strings, booleans, arrays and nested objects.
// Non-finite numbers are written as null (JSON has no NaN).
#pragma once

#include <string>
#include <vector>

namespace stria {

class JsonWriter {
 public:
  JsonWriter& BeginObject();                 // {  (at the top, or as an array element)
  JsonWriter& BeginObject(const std::string& key);
  JsonWriter& EndObject();
  JsonWriter& BeginArray(const std::string& key);
  JsonWriter& EndArray();
  JsonWriter& Add(const std::string& key, double value);
  JsonWriter& Add(const std::string& key, int64_t value);
  JsonWriter& Add(const std::string& key, int value) { return Add(key, static_cast<int64_t>(value)); }
  JsonWriter& Add(const std::string& key, bool value);
  JsonWriter& Add(const std::string& key, const std::string& value);
  JsonWriter& Add(const std::string& key, const char* value) { return Add(key, std::string(value)); }
  JsonWriter& AddElement(double value);      // a number inside an array

  // The document so far, with a final newline once every object and array is closed.
  std::string str() const;

 private:
  void Separate();
  void Key(const std::string& key);
  JsonWriter& Close(char bracket);
  std::string out_;
  std::vector<bool> first_;  // per open container: no element written yet
};

// `text` quoted and escaped as a JSON string.
std::string JsonQuote(const std::string& text);

}  // namespace stria
