#include <filesystem>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/json_writer.h"
#include "util/options.h"
#include "util/parse.h"
#include "util/test_util.h"

namespace stria {
namespace {

using testing::HasSubstr;

TEST(ErrorTest, CheckThrowsInternalErrorWithLocationAndDetail) {
  try {
    const int width = 3;
    STRIA_CHECK_EQ(width, 4) << "image width";
    FAIL() << "no throw";
  } catch (const InternalError& e) {
    EXPECT_THAT(e.what(), HasSubstr("util_test.cc"));
    EXPECT_THAT(e.what(), HasSubstr("width"));
    EXPECT_THAT(e.what(), HasSubstr("3 vs 4"));
    EXPECT_THAT(e.what(), HasSubstr("image width"));
  }
}

TEST(ErrorTest, InputMessageNamesWhereWhatAndRemedy) {
  EXPECT_EQ(InputMessage("a.png", "missing", "Re-record it"), "a.png: missing. Re-record it");
  EXPECT_EQ(InputMessage("a.png", "missing"), "a.png: missing");
}

struct SampleOptions {
  double min_contrast = 0.1;  // fraction of full scale
  int bits = 10;
  std::string Check() const {
    STRIA_CHECK_OPTION_GE(min_contrast, 0.0);
    STRIA_CHECK_OPTION_LT(min_contrast, 1.0);
    STRIA_CHECK_OPTION_GT(bits, 0);
    return {};
  }
};

TEST(OptionsTest, CheckNamesTheViolatedConstraint) {
  SampleOptions options;
  EXPECT_EQ(options.Check(), "");
  options.min_contrast = -1;
  EXPECT_EQ(options.Check(), "min_contrast = -1; must be >= 0");
  EXPECT_THAT(InputErrorText([&] { ThrowIfInvalid(options, "SampleOptions"); }),
              HasSubstr("SampleOptions: min_contrast = -1; must be >= 0"));
}

TEST(ParseTest, TheWholeTextMustBeTheNumber) {
  EXPECT_EQ(ParseInt("1024"), 1024);
  EXPECT_EQ(ParseInt("-3"), -3);
  EXPECT_FALSE(ParseInt(""));
  EXPECT_FALSE(ParseInt("12px"));
  EXPECT_FALSE(ParseInt("wide"));
  EXPECT_FALSE(ParseInt("99999999999"));
  EXPECT_EQ(ParseDouble("0.25"), 0.25);
  EXPECT_EQ(ParseDouble("1e3"), 1000.0);
  EXPECT_FALSE(ParseDouble("0.25mm"));
  EXPECT_FALSE(ParseDouble(""));
}

TEST(FileUtilTest, AtomicWriteReplacesAndLeavesNoTemporary) {
  const std::string folder = MakeTestFolder();
  const std::string path = folder + "/a.txt";
  WriteFileAtomic(path, "first");
  WriteFileAtomic(path, "second");
  EXPECT_EQ(ReadFile(path), "second");
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

TEST(FileUtilTest, ErrorsNameThePath) {
  EXPECT_THAT(InputErrorText([] { ReadFile("/nonexistent/stria/x.txt"); }),
              HasSubstr("/nonexistent/stria/x.txt: no such file"));
  EXPECT_THAT(InputErrorText([] { WriteFileAtomic("/nonexistent/stria/x.txt", "x"); }),
              HasSubstr("/nonexistent/stria/x.txt.tmp: cannot create file"));
}

TEST(FileUtilTest, RelativePathClimbsOutOfTheBase) {
  EXPECT_EQ(RelativePath("/data/images/a.png", "/data/sessions/s1"), "../../images/a.png");
  EXPECT_EQ(RelativePath("/data/s1/frames/a.png", "/data/s1"), "frames/a.png");
}

TEST(FileUtilTest, ListFilesSortsAndFilters) {
  const std::string folder = MakeTestFolder();
  for (const char* name : {"b.png", "a.PNG", "c.txt"}) WriteFileAtomic(folder + "/" + name, "x");
  const auto files = ListFiles(folder, {".png"});
  ASSERT_EQ(files.size(), 2u);
  EXPECT_THAT(files[0], HasSubstr("a.PNG"));
  EXPECT_THAT(files[1], HasSubstr("b.png"));
}

TEST(ImageIoTest, RoundTripsSixteenBitPngBitForBit) {
  const std::string path = MakeTestFolder() + "/frame.png";
  cv::Mat image(7, 5, CV_16UC1);
  cv::randu(image, 0, 65535);
  WritePng(path, image);
  const cv::Mat back = ReadImage(path, {5, 7, 16, 1});
  EXPECT_EQ(cv::norm(image, back, cv::NORM_INF), 0.0);
}

TEST(ImageIoTest, BadImagesGetClearErrors) {
  const std::string folder = MakeTestFolder();
  EXPECT_THAT(InputErrorText([&] { ReadImage(folder + "/none.png"); }), HasSubstr("none.png: image file is missing"));

  const std::string good = folder + "/good.png";
  WritePng(good, cv::Mat(4, 6, CV_8UC1, cv::Scalar(9)));
  EXPECT_THAT(InputErrorText([&] { ReadImage(good, {8, 4, 0, 0}); }), HasSubstr("is 6x4, expected 8x4"));
  EXPECT_THAT(InputErrorText([&] { ReadImage(good, {0, 0, 16, 0}); }),
              HasSubstr("8-bit samples, expected 16-bit"));

  const std::string bytes = ReadFile(good);
  const std::string truncated = folder + "/truncated.png";
  WriteFileAtomic(truncated, bytes.substr(0, bytes.size() / 2));
  EXPECT_THAT(InputErrorText([&] { ReadImage(truncated); }), HasSubstr("truncated.png: image"));

  const std::string garbage = folder + "/garbage.png";
  WriteFileAtomic(garbage, "not an image at all");
  EXPECT_THAT(InputErrorText([&] { ReadImage(garbage); }), HasSubstr("unreadable or truncated"));
}

TEST(ImageIoTest, FloatTiffKeepsNaN) {
  const std::string path = MakeTestFolder() + "/depth.tiff";
  cv::Mat depth(2, 2, CV_32FC1, cv::Scalar(512.25));
  depth.at<float>(0, 1) = std::numeric_limits<float>::quiet_NaN();
  WriteFloatTiff(path, depth);
  const cv::Mat back = ReadImage(path);
  ASSERT_EQ(back.type(), CV_32FC1);
  EXPECT_EQ(back.at<float>(0, 0), 512.25f);
  EXPECT_TRUE(std::isnan(back.at<float>(0, 1)));

  // Three channels (normals) must stay exact too: OpenCV's default for them is lossy.
  cv::Mat normals(16, 16, CV_32FC3);
  cv::randu(normals, -1.0, 1.0);
  normals.at<cv::Vec3f>(3, 4)[1] = std::numeric_limits<float>::quiet_NaN();
  WriteFloatTiff(path, normals);
  const cv::Mat back3 = ReadImage(path);
  ASSERT_EQ(back3.type(), CV_32FC3);
  EXPECT_TRUE(std::isnan(back3.at<cv::Vec3f>(3, 4)[1]));
  normals.at<cv::Vec3f>(3, 4)[1] = 0;
  cv::Mat restored = back3.clone();
  restored.at<cv::Vec3f>(3, 4)[1] = 0;
  EXPECT_EQ(cv::norm(normals, restored, cv::NORM_INF), 0.0);
}

TEST(JsonWriterTest, WritesNestedDocument) {
  JsonWriter json;
  json.BeginObject().Add("coverage", 0.995).Add("name", "pla\"ne").Add("ok", true).Add("nan", std::nan(""));
  json.BeginArray("poses").AddElement(1).AddElement(2.5).EndArray();
  json.BeginObject("inner").Add("n", 3).EndObject();
  json.EndObject();
  EXPECT_EQ(json.str(),
            "{\n  \"coverage\": 0.995,\n  \"name\": \"pla\\\"ne\",\n  \"ok\": true,\n  \"nan\": null,\n"
            "  \"poses\": [\n    1,\n    2.5\n  ],\n  \"inner\": {\n    \"n\": 3\n  }\n}\n");
}

}  // namespace
}  // namespace stria
