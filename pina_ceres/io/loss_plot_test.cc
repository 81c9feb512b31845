#include "pina_ceres/io/loss_plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// Pixels of exactly `color`.
int CountColor(const Image<uint8_t>& image,
               const std::array<uint8_t, 3>& color) {
  int count = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      count += image.at(x, y, 0) == color[0] && image.at(x, y, 1) == color[1] &&
               image.at(x, y, 2) == color[2];
    }
  }
  return count;
}

// Pixels darker than light grey (axes, text).
int CountDark(const Image<uint8_t>& image) {
  int count = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      count += image.at(x, y, 0) < 128 && image.at(x, y, 1) < 128 &&
               image.at(x, y, 2) < 128;
    }
  }
  return count;
}

LossSeries Decay(const std::string& name, double scale) {
  LossSeries series{name, {}};
  for (int i = 0; i <= 100; ++i) {
    series.points.push_back({0.2 * i, scale * std::exp(-0.1 * i)});
  }
  return series;
}

TEST(LossPlot, HasTheRequestedSize) {
  LossPlotOptions options;
  options.width = 640;
  options.height = 360;
  const Image<uint8_t> image = RenderLossPlot({Decay("poses", 1.0)}, options);
  EXPECT_EQ(image.width, 640);
  EXPECT_EQ(image.height, 360);
  EXPECT_EQ(image.channels, 3);

  const std::string path = JoinPath(MakeTestDir(), "losses.png");
  WriteLossPlot(path, {Decay("poses", 1.0)}, options);
  const Image<uint8_t> read = ReadColorImage(path);
  EXPECT_EQ(read.width, 640);
  EXPECT_EQ(read.height, 360);
  EXPECT_EQ(read.pixels, image.pixels);
}

TEST(LossPlot, DecreasingCurveGoesDownFromLeftToRight) {
  const Image<uint8_t> image =
      RenderLossPlot({Decay("networks", 5.0)}, LossPlotOptions());
  const std::array<uint8_t, 3> color = LossPlotColor(0);
  // Column-wise mean row of the curve's colour, over the columns the curve
  // covers without a gap (the legend's swatch lies beyond a gap, right of
  // the plot).
  std::vector<double> mean_rows;
  for (int x = 0; x < image.width; ++x) {
    double sum = 0;
    int count = 0;
    for (int y = 0; y < image.height; ++y) {
      if (image.at(x, y, 0) == color[0] && image.at(x, y, 1) == color[1] &&
          image.at(x, y, 2) == color[2]) {
        sum += y;
        ++count;
      }
    }
    if (count == 0) {
      if (!mean_rows.empty()) break;
      continue;
    }
    mean_rows.push_back(sum / count);
  }
  ASSERT_GT(mean_rows.size(), 300u);  // Most of the plot's width.
  for (size_t k = 1; k < mean_rows.size(); ++k) {
    EXPECT_GE(mean_rows[k], mean_rows[k - 1] - 1.0) << "column " << k;
  }
  for (size_t k = 20; k < mean_rows.size(); k += 20) {
    EXPECT_GT(mean_rows[k], mean_rows[k - 20]) << "column " << k;
  }
  // From near the top to near the bottom of a 480-pixel image.
  EXPECT_GT(mean_rows.back() - mean_rows.front(), 250.0);
}

TEST(LossPlot, EverySeriesHasItsOwnColour) {
  const Image<uint8_t> image = RenderLossPlot(
      {Decay("poses", 1.0), Decay("networks", 100.0), Decay("terms", 1e-3)},
      LossPlotOptions());
  for (int s = 0; s < 3; ++s) {
    EXPECT_GT(CountColor(image, LossPlotColor(s)), 200) << s;
    EXPECT_NE(LossPlotColor(s), LossPlotColor(s + 1));
  }
}

TEST(LossPlot, NoDataStillDrawsTheAxes) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const LossSeries unusable{
      "poses", {{0.0, 0.0}, {1.0, -2.0}, {2.0, nan}, {3.0, inf}, {nan, 1.0}}};
  for (const std::vector<LossSeries>& series :
       {std::vector<LossSeries>{}, std::vector<LossSeries>{unusable}}) {
    const Image<uint8_t> image = RenderLossPlot(series, LossPlotOptions());
    EXPECT_EQ(image.width, 800);
    EXPECT_EQ(image.height, 480);
    EXPECT_GT(CountDark(image), 1000);  // The frame and "no data".
    EXPECT_EQ(CountColor(image, LossPlotColor(0)), 0);
    const std::string path = JoinPath(MakeTestDir(), "losses.png");
    WriteLossPlot(path, series, LossPlotOptions());
    EXPECT_EQ(ReadColorImage(path).width, 800);
  }
}

TEST(LossPlot, SkipsValuesItCannotShow) {
  LossSeries series = Decay("poses", 1.0);
  series.points.push_back({5.0, 0.0});
  series.points.push_back({6.0, -1.0});
  series.points.push_back({7.0, std::numeric_limits<double>::quiet_NaN()});
  const Image<uint8_t> with = RenderLossPlot({series}, LossPlotOptions());
  const Image<uint8_t> without =
      RenderLossPlot({Decay("poses", 1.0)}, LossPlotOptions());
  EXPECT_EQ(with.pixels, without.pixels);
}

TEST(LossPlot, ParsesPinaFitsCsv) {
  // As pina_fit writes it.
  const std::string csv =
      "stage,round,iteration,seconds,loss\n"
      "poses,0,0,0.0123,45.6\n"
      "poses,0,1,0.0456,12.3\n"
      "networks,0,0,0.21,3.5\n"
      "networks,0,1,0.4,2.25e-05\n"
      "poses,1,0,0.61,0\n";
  const std::vector<LossSeries> series = ParseLossesCsv(csv, "losses.csv");
  ASSERT_EQ(series.size(), 2u);
  EXPECT_EQ(series[0].name, "poses");
  ASSERT_EQ(series[0].points.size(), 3u);
  EXPECT_DOUBLE_EQ(series[0].points[1].seconds, 0.0456);
  EXPECT_DOUBLE_EQ(series[0].points[1].value, 12.3);
  EXPECT_DOUBLE_EQ(series[0].points[2].value, 0.0);  // Kept as written.
  EXPECT_EQ(series[1].name, "networks");
  ASSERT_EQ(series[1].points.size(), 2u);
  EXPECT_DOUBLE_EQ(series[1].points[1].value, 2.25e-05);

  const std::string path = JoinPath(MakeTestDir(), "losses.csv");
  WriteStringAtomically(path, csv);
  EXPECT_EQ(ReadLossesCsv(path).size(), 2u);
}

TEST(LossPlot, ParsesPinaPretrainsCsvAndTermColumns) {
  // As pina_pretrain writes it: the gradient norm is not a loss.
  const std::vector<LossSeries> pretrain = ParseLossesCsv(
      "stage,iteration,seconds,loss,gradient_norm\n"
      "pretrain_skinning,0,0.01,0.5,2\n"
      "pretrain_shape,0,0.02,0.25,3\r\n",
      "losses.csv");
  ASSERT_EQ(pretrain.size(), 2u);
  EXPECT_EQ(pretrain[0].name, "pretrain_skinning");
  EXPECT_EQ(pretrain[1].name, "pretrain_shape");
  EXPECT_DOUBLE_EQ(pretrain[1].points[0].value, 0.25);

  // Per-term columns; an empty field has no point.
  const std::vector<LossSeries> terms = ParseLossesCsv(
      "stage,round,iteration,seconds,loss,sdf,eikonal\n"
      "networks,0,0,1,2,1.5,\n"
      "networks,0,1,2,1,0.75,0.25\n",
      "losses.csv");
  ASSERT_EQ(terms.size(), 3u);
  EXPECT_EQ(terms[1].name, "networks sdf");
  EXPECT_EQ(terms[1].points.size(), 2u);
  EXPECT_EQ(terms[2].name, "networks eikonal");
  ASSERT_EQ(terms[2].points.size(), 1u);
  EXPECT_DOUBLE_EQ(terms[2].points[0].seconds, 2.0);
}

TEST(LossPlot, BadCsvThrowsNamingTheLine) {
  const auto message = [](const std::string& csv) {
    try {
      ParseLossesCsv(csv, "out/losses.csv");
    } catch (const InputError& error) {
      return std::string(error.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("stage,iteration,seconds\nposes,0,1\n").find("'loss'"),
            std::string::npos);
  EXPECT_NE(message("stage,seconds,loss\nposes,1\n").find("out/losses.csv:2"),
            std::string::npos);
  EXPECT_NE(message("stage,seconds,loss\nposes,1,x\n").find("'x'"),
            std::string::npos);
  EXPECT_NE(message("").find("no header"), std::string::npos);
}

}  // namespace
}  // namespace pina
