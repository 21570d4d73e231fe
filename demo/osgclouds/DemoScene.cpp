// The demo's scene: see DemoScene.h.
#include "DemoScene.h"

#include <osgClouds/CloudTechnique>
#include <osgClouds/GridSampling>
#include <osgClouds/LightVolume>
#include <osgClouds/LightingEngine>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/Shaders>
#include <osgClouds/VolumeFile>

#include <osg/BlendFunc>
#include <osg/ColorMask>
#include <osg/Depth>
#include <osg/Geode>
#include <osg/Geometry>
#include <osg/Notify>
#include <osg/Program>
#include <osgDB/ReadFile>
#include <osgDB/WriteFile>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

namespace demo
{

namespace
{
double hashCorner(int x, int y, unsigned seed)
{
    unsigned h = unsigned(x) * 374761393u + unsigned(y) * 668265263u + seed * 2246822519u;
    h = (h ^ (h >> 13)) * 1274126177u;
    h ^= h >> 16;
    return double(h & 0xffffffu) / double(0xffffffu);
}

double valueNoise(double x, double y, unsigned seed)
{
    const int xi = int(std::floor(x)), yi = int(std::floor(y));
    const double fx = x - xi, fy = y - yi;
    const double sx = fx * fx * (3.0 - 2.0 * fx), sy = fy * fy * (3.0 - 2.0 * fy);
    const double a = hashCorner(xi, yi, seed), b = hashCorner(xi + 1, yi, seed),
                 c = hashCorner(xi, yi + 1, seed), d = hashCorner(xi + 1, yi + 1, seed);
    return (a * (1 - sx) + b * sx) * (1 - sy) + (c * (1 - sx) + d * sx) * sy;
}

double fbm(double x, double y)
{
    double sum = 0.0, amp = 0.5, norm = 0.0;
    for (int o = 0; o < 6; ++o)
    {
        sum += amp * valueNoise(x, y, 17u + unsigned(o));
        norm += amp;
        x *= 2.03;
        y *= 2.03;
        amp *= 0.5;
    }
    return sum / norm;
}

double smooth(double x)
{
    x = std::min(1.0, std::max(0.0, x));
    return x * x * (3.0 - 2.0 * x);
}

} // namespace

DemoScene::DemoScene(const Options& options) : _options(options)
{
    _root = new osg::Group;
    _root->setName("osgclouds demo");

    osg::ref_ptr<const osgClouds::CloudVolume> volume;
    std::string error;
    if (_options.volumeFile.empty())
        volume = osgClouds::makeProceduralCumulus(osgClouds::ProceduralCumulusParams(), &error).get();
    else
    {
        // A WRF file brings its own ground (HGT), laid under its clouds by buildTerrain().
        osgClouds::WrfReport wrf;
        volume = osgClouds::readVolumeFile(_options.volumeFile, error, osgClouds::WrfOptions(), &wrf);
        _surfaceHeight = wrf.surfaceHeight;
    }
    if (!volume)
        throw std::runtime_error(error.empty() ? "no cloud volume" : error);

    const osg::BoundingBoxd occupied = osgClouds::occupiedBox(*volume);
    const osg::BoundingBoxd grid = volume->getGrid().bounds();
    // occupiedBox is in the grid's local frame (from its minimum corner).
    _layerBase = grid.zMin() + (occupied.valid() ? occupied.zMin() : 0.0);
    _layerTop = grid.zMin() + (occupied.valid() ? occupied.zMax() : grid.zMax() - grid.zMin());
    _extent = std::max(grid.xMax() - grid.xMin(), grid.yMax() - grid.yMin());

    _clouds = new osgClouds::CloudNode;
    _clouds->setName("clouds");
    _clouds->setVolume(volume.get());
    // Relights below the frame but never starved: at SCHED_IDLE (the kit's default) they stop
    // behind a software renderer, or any busy process (two recordings side by side never
    // finished); at normal priority they slow the timed frames of a recording.
    _clouds->getLightingEngine()->setWorkerPriority(
        _options.lightPriority >= 0 ? osgClouds::LightingEngine::WorkerPriority(_options.lightPriority)
                                    : osgClouds::LightingEngine::PRIORITY_BACKGROUND);
    setMode(_options.mode);

    _sunDir = new osg::Uniform("u_sunDirection", osg::Vec3(0.0f, 0.0f, 1.0f));
    _sunColor = new osg::Uniform("u_sunColor", osg::Vec3(1.0f, 1.0f, 1.0f));
    _skyColor = new osg::Uniform("u_skyColor", osg::Vec3(1.0f, 1.0f, 1.0f));
    _hazeColor = new osg::Uniform("u_hazeColor", osg::Vec3(0.8f, 0.85f, 0.9f));
    _hazeDensity = new osg::Uniform("u_hazeDensity", 0.0f);
    _hazeInvScaleHeight =
        new osg::Uniform("u_hazeInvScaleHeight", float(_clouds->getRenderSettings().hazeInvScaleHeight()));
    _invViewProj = new osg::Uniform("u_invViewProj", osg::Matrixf());
    _eye = new osg::Uniform("u_eye", osg::Vec3(0.0f, 0.0f, 0.0f));
    osg::StateSet* rootState = _root->getOrCreateStateSet();
    for (osg::Uniform* u : {_sunDir.get(), _sunColor.get(), _skyColor.get(), _hazeColor.get(),
                            _hazeDensity.get(), _hazeInvScaleHeight.get()})
        rootState->addUniform(u);
    // The lighting uniforms change every frame while a draw may read them.
    rootState->setDataVariance(osg::Object::DYNAMIC);

    buildSky();
    buildTerrain();
    _root->addChild(_clouds.get());
    if (_options.hud)
        buildHud();
    setShadows(_options.shadows);
    setHaze(_options.visibilityKm > 0.0);
    setDetail(_options.detailStrength > 0.0);
    planFlight();
}

void DemoScene::setMode(const std::string& name)
{
    osgClouds::CloudMode mode;
    if (!osgClouds::CloudMode::preset(name, mode))
        return;
    // The scene keeps deciding in-cloud and scene depth itself.
    const osgClouds::CloudEffects keep = _clouds->getEffects();
    _clouds->setMode(mode);
    osgClouds::CloudEffects e = _clouds->getEffects();
    e.inCloud = keep.inCloud;
    e.sceneDepth = true;
    _clouds->setEffects(e);
    _modeName = name;
    setDetail(_detailOn);
}

void DemoScene::setDetail(bool on)
{
    // At the options' strength, full strength when none was asked for (the cost table's row).
    _detailOn = on;
    osgClouds::RenderSettings s = _clouds->getRenderSettings();
    s.detailStrength = on ? (_options.detailStrength > 0.0 ? _options.detailStrength : 1.0) : 0.0;
    _clouds->setRenderSettings(s);
}

void DemoScene::setShadows(bool on)
{
    _shadowsOn = on;
    if (!_terrain.valid())
        return;
    osg::StateSet* ss = _terrain->getOrCreateStateSet();
    if (on)
    {
        _clouds->addShadowReceiver(_terrain.get());
        ss->setDefine("DEMO_SHADOWS");
    }
    else
    {
        _clouds->removeShadowReceiver(_terrain.get());
        ss->removeDefine("DEMO_SHADOWS");
    }
}

void DemoScene::setHaze(bool on)
{
    _hazeOn = on && _options.visibilityKm > 0.0;
    osg::StateSet* ss = _root->getOrCreateStateSet();
    // Koschmieder: 2 % contrast at the visibility along the ground (height 0); the clouds get the
    // same air as the terrain, thinning with height as the node's hazeScaleHeight says.
    const double density = _hazeOn ? 3.912 / (_options.visibilityKm * 1000.0) : 0.0;
    _hazeDensity->set(float(density));
    osg::Vec3f color;
    _hazeColor->get(color);
    _clouds->setHaze(density, osg::Vec3d(color));
    if (_hazeOn)
        ss->setDefine("DEMO_HAZE");
    else
        ss->removeDefine("DEMO_HAZE");
}

namespace
{
// A heightfield of nx x ny posts, post (i, j) at origin + (i, j) * step with height z[j nx + i],
// tinted from green through brown to grey between low and high, lit by normals from central
// differences (one-sided at the edges).
osg::ref_ptr<osg::Geode> heightfield(int nx, int ny, const osg::Vec2d& origin, const osg::Vec2d& step,
                                     const std::vector<double>& z, double low, double high)
{
    auto at = [&](int i, int j)
    {
        return z[std::size_t(std::clamp(j, 0, ny - 1)) * std::size_t(nx) +
                 std::size_t(std::clamp(i, 0, nx - 1))];
    };
    const double relief = std::max(high - low, 1.0);
    osg::ref_ptr<osg::Vec3Array> v = new osg::Vec3Array;
    osg::ref_ptr<osg::Vec3Array> nrm = new osg::Vec3Array;
    osg::ref_ptr<osg::Vec4Array> col = new osg::Vec4Array;
    for (int j = 0; j < ny; ++j)
        for (int i = 0; i < nx; ++i)
        {
            const double h = at(i, j);
            v->push_back(
                osg::Vec3(float(origin.x() + i * step.x()), float(origin.y() + j * step.y()), float(h)));
            const double ddx = (at(i + 1, j) - at(i - 1, j)) /
                               (double(std::min(i + 1, nx - 1) - std::max(i - 1, 0)) * step.x());
            const double ddy = (at(i, j + 1) - at(i, j - 1)) /
                               (double(std::min(j + 1, ny - 1) - std::max(j - 1, 0)) * step.y());
            osg::Vec3d normal(-(nx > 1 ? ddx : 0.0), -(ny > 1 ? ddy : 0.0), 1.0);
            normal.normalize();
            nrm->push_back(osg::Vec3(normal));
            const double t = std::clamp((h - low) / relief, 0.0, 1.0);
            const osg::Vec4 lo(0.22f, 0.32f, 0.14f, 1.0f), mid(0.38f, 0.33f, 0.22f, 1.0f),
                hi(0.55f, 0.54f, 0.52f, 1.0f);
            col->push_back(t < 0.5 ? lo * float(1.0 - 2.0 * t) + mid * float(2.0 * t)
                                   : mid * float(2.0 - 2.0 * t) + hi * float(2.0 * t - 1.0));
        }
    osg::ref_ptr<osg::Geometry> geom = new osg::Geometry;
    geom->setVertexArray(v.get());
    geom->setNormalArray(nrm.get(), osg::Array::BIND_PER_VERTEX);
    geom->setColorArray(col.get(), osg::Array::BIND_PER_VERTEX);
    for (int j = 0; j + 1 < ny; ++j)
    {
        osg::ref_ptr<osg::DrawElementsUInt> strip = new osg::DrawElementsUInt(GL_TRIANGLE_STRIP);
        for (int i = 0; i < nx; ++i)
        {
            strip->push_back(unsigned((j + 1) * nx + i));
            strip->push_back(unsigned(j * nx + i));
        }
        geom->addPrimitiveSet(strip.get());
    }
    geom->setUseVertexBufferObjects(true);
    osg::ref_ptr<osg::Geode> geode = new osg::Geode;
    geode->addDrawable(geom.get());
    geode->setName("terrain");
    return geode;
}
} // namespace

void DemoScene::buildTerrain()
{
    if (!_options.terrainFile.empty())
    {
        _terrain = osgDB::readRefNodeFile(_options.terrainFile);
        if (!_terrain)
            throw std::runtime_error("cannot read the terrain " + _options.terrainFile);
        const osg::BoundingSphere b = _terrain->getBound();
        _terrainBase = b.center().z() - b.radius();
        _terrainTop = b.center().z() + b.radius();
        _terrainSource = _options.terrainFile;
    }
    else if (!_surfaceHeight.empty() &&
             _surfaceHeight.size() == std::size_t(_clouds->getVolume()->getGrid().nx) *
                                          std::size_t(_clouds->getVolume()->getGrid().ny))
    {
        // The weather file's own ground (HGT) at its columns' centres, where its clouds stand,
        // continued a fifth of the domain beyond its edges at the edge heights (the horizon
        // shows ground, not the end of the world).
        const osgClouds::VolumeGrid& g = _clouds->getVolume()->getGrid();
        _terrainBase = *std::min_element(_surfaceHeight.begin(), _surfaceHeight.end());
        _terrainTop = *std::max_element(_surfaceHeight.begin(), _surfaceHeight.end());
        const int pad = std::max(2, std::max(g.nx, g.ny) / 5);
        const int nx = g.nx + 2 * pad, ny = g.ny + 2 * pad;
        std::vector<double> z(std::size_t(nx) * std::size_t(ny));
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i)
                z[std::size_t(j) * std::size_t(nx) + std::size_t(i)] =
                    _surfaceHeight[std::size_t(std::clamp(j - pad, 0, g.ny - 1)) * std::size_t(g.nx) +
                                   std::size_t(std::clamp(i - pad, 0, g.nx - 1))];
        _terrain = heightfield(
            nx, ny, osg::Vec2d(g.origin.x() + (0.5 - pad) * g.dx, g.origin.y() + (0.5 - pad) * g.dy),
            osg::Vec2d(g.dx, g.dy), z, _terrainBase, _terrainTop);
        _terrainSource = "HGT";
    }
    else
    {
        // A heightfield under the clouds and around them: 600 m of relief, its floor 100 m below
        // the grid's bottom (the lowest surface for weather data), tinted by height.
        const osg::BoundingBoxd grid = _clouds->getVolume()->getGrid().bounds();
        const double size = std::min(1.4 * _extent, 800e3);
        const int n = 192;
        const double relief = 600.0;
        _terrainBase = grid.zMin() - 100.0;
        _terrainTop = _terrainBase + relief;
        const osg::Vec2d corner(grid.center().x() - 0.5 * size, grid.center().y() - 0.5 * size);
        const double step = size / (n - 1);
        std::vector<double> z(std::size_t(n) * n);
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
            {
                const double f = fbm((corner.x() + i * step) / 30e3, (corner.y() + j * step) / 30e3);
                z[std::size_t(j) * n + std::size_t(i)] = _terrainBase + relief * smooth(1.6 * f - 0.35);
            }
        _terrain = heightfield(n, n, corner, osg::Vec2d(step, step), z, _terrainBase, _terrainTop);
        _terrainSource = "procedural";
    }
    if (!_options.terrainOut.empty())
    {
        // The geometry alone: the demo's program below needs the demo's uniforms.
        if (!osgDB::writeNodeFile(*_terrain, _options.terrainOut))
            throw std::runtime_error("cannot write the terrain to " + _options.terrainOut);
        std::fprintf(stderr, "osgclouds: terrain written to %s\n", _options.terrainOut.c_str());
    }
    osg::ref_ptr<osg::Program> program = new osg::Program;
    program->setName("demo terrain");
    program->addShader(new osg::Shader(osg::Shader::VERTEX, osgClouds::shaderSource("demo_terrain.vert")));
    program->addShader(new osg::Shader(osg::Shader::FRAGMENT, osgClouds::shaderSource("demo_terrain.frag")));
    program->addShader(osgClouds::CloudNode::getShadowShader());
    _terrain->getOrCreateStateSet()->setAttributeAndModes(program.get());
    _root->addChild(_terrain.get());
}

void DemoScene::buildSky()
{
    osg::ref_ptr<osg::Geometry> quad = new osg::Geometry;
    osg::ref_ptr<osg::Vec3Array> v = new osg::Vec3Array;
    v->push_back(osg::Vec3(-1.0f, -1.0f, 0.0f));
    v->push_back(osg::Vec3(1.0f, -1.0f, 0.0f));
    v->push_back(osg::Vec3(1.0f, 1.0f, 0.0f));
    v->push_back(osg::Vec3(-1.0f, 1.0f, 0.0f));
    quad->setVertexArray(v.get());
    quad->addPrimitiveSet(new osg::DrawArrays(GL_QUADS, 0, 4));
    quad->setCullingActive(false);
    quad->setUseVertexBufferObjects(true);
    _sky = new osg::Geode;
    _sky->setName("sky");
    _sky->addDrawable(quad.get());
    _sky->setCullingActive(false);
    osg::StateSet* ss = _sky->getOrCreateStateSet();
    osg::ref_ptr<osg::Program> program = new osg::Program;
    program->setName("demo sky");
    program->addShader(new osg::Shader(osg::Shader::VERTEX, osgClouds::shaderSource("demo_sky.vert")));
    program->addShader(new osg::Shader(osg::Shader::FRAGMENT, osgClouds::shaderSource("demo_sky.frag")));
    ss->setAttributeAndModes(program.get());
    ss->addUniform(_invViewProj.get());
    ss->addUniform(_eye.get());
    // First, at the far plane, writing no depth: everything else draws over it.
    ss->setRenderBinDetails(-1, "RenderBin");
    ss->setAttributeAndModes(new osg::Depth(osg::Depth::LEQUAL, 0.0, 1.0, false));
    ss->setMode(GL_CULL_FACE, osg::StateAttribute::OFF);
    _root->addChild(_sky.get());
}

void DemoScene::buildHud()
{
    _hudCamera = new osg::Camera;
    _hudCamera->setReferenceFrame(osg::Transform::ABSOLUTE_RF);
    _hudCamera->setProjectionMatrixAsOrtho2D(0, _options.width, 0, _options.height);
    _hudCamera->setViewMatrix(osg::Matrix::identity());
    _hudCamera->setClearMask(GL_DEPTH_BUFFER_BIT);
    _hudCamera->setRenderOrder(osg::Camera::POST_RENDER);
    _hudCamera->setAllowEventFocus(false);
    _hudText = new osgText::Text;
    _hudText->setCharacterSize(std::max(10.0f, float(_options.height) / 36.0f));
    _hudText->setPosition(
        osg::Vec3(8.0f, float(_options.height) - 8.0f - _hudText->getCharacterHeight(), 0.0f));
    _hudText->setColor(osg::Vec4(1.0f, 1.0f, 0.85f, 1.0f));
    _hudText->setBackdropType(osgText::Text::OUTLINE);
    _hudText->setDataVariance(osg::Object::DYNAMIC);
    _hudText->setText("computing the first light...");
    osg::ref_ptr<osg::Geode> geode = new osg::Geode;
    geode->addDrawable(_hudText.get());
    osg::StateSet* ss = geode->getOrCreateStateSet();
    ss->setMode(GL_LIGHTING, osg::StateAttribute::OFF);
    ss->setMode(GL_DEPTH_TEST, osg::StateAttribute::OFF);
    // The text keeps the frame opaque (PNG frames have alpha), and the scene's programs must not
    // reach it.
    ss->setAttributeAndModes(new osg::ColorMask(true, true, true, false));
    ss->setAttributeAndModes(new osg::Program, osg::StateAttribute::ON | osg::StateAttribute::PROTECTED);
    _hudCamera->addChild(geode.get());
    _root->addChild(_hudCamera.get());
}

void DemoScene::planFlight()
{
    // Through the densest column near the middle of the domain: the eye starts under the cloud
    // base, enters the cloud at half its depth there and ends above the layer's top.
    const osgClouds::CloudVolume& v = *_clouds->getVolume();
    const osgClouds::VolumeGrid& g = v.getGrid();
    double best = -1.0;
    int bi = g.nx / 2, bj = g.ny / 2, k0 = 0, k1 = g.nz - 1;
    for (int j = g.ny / 4; j < 3 * g.ny / 4; ++j)
        for (int i = g.nx / 4; i < 3 * g.nx / 4; ++i)
        {
            double tau = 0.0;
            for (int k = 0; k < g.nz; ++k)
                tau += double(v.extinction(i, j, k)) * g.dz(k);
            if (tau > best)
            {
                best = tau;
                bi = i;
                bj = j;
            }
        }
    for (k0 = 0; k0 < g.nz - 1 && v.extinction(bi, bj, k0) <= 0.0f; ++k0)
    {
    }
    for (k1 = g.nz - 1; k1 > 0 && v.extinction(bi, bj, k1) <= 0.0f; --k1)
    {
    }
    const double cx = g.origin.x() + (bi + 0.5) * g.dx, cy = g.origin.y() + (bj + 0.5) * g.dy;
    const double zIn = g.origin.z() + 0.5 * (g.zLevels[std::size_t(k0)] + g.zLevels[std::size_t(k1) + 1]);
    const double run = std::min(25e3, _extent / 3.0);
    const double low = std::max(_terrainTop + 300.0, _layerBase - 600.0);
    _flightStart = osg::Vec3d(cx - run, cy - 0.3 * run, low);
    _flightCore = osg::Vec3d(cx, cy, zIn);
    _flightEnd = osg::Vec3d(cx + run, cy + 0.3 * run, _layerTop + 1000.0);
}

void DemoScene::flightAt(double t, osg::Vec3d& eye, osg::Vec3d& center) const
{
    auto at = [this](double s)
    {
        s = std::min(1.0, std::max(0.0, s));
        // Level under the base for the first third, a climb through the cloud, level above.
        const osg::Vec3d a = _flightStart, c = _flightCore, b = _flightEnd;
        const double x = s < 0.5 ? s * 2.0 : (s - 0.5) * 2.0;
        const osg::Vec3d from = s < 0.5 ? a : c, to = s < 0.5 ? c : b;
        osg::Vec3d p = from + (to - from) * x;
        const double climb = s < 0.5 ? smooth((x - 0.5) * 2.0) : smooth(x * 2.0);
        p.z() = from.z() + (to.z() - from.z()) * climb;
        return p;
    };
    const double s = t / _options.flightSeconds;
    eye = at(s);
    osg::Vec3d ahead = at(s + 0.02) - eye;
    if (ahead.length2() < 1e-6)
        ahead = _flightEnd - _flightCore;
    ahead.normalize();
    // Look ahead and a little down, as a pilot does.
    center = eye + ahead * 1000.0 - osg::Vec3d(0.0, 0.0, 60.0);
}

osg::Matrixd DemoScene::projection(double aspect) const
{
    return osg::Matrixd::perspective(55.0, aspect, 30.0, std::max(2.5 * _extent, 100e3));
}

double DemoScene::localHoursAt(double t) const
{
    return _options.start.localHours + _options.sunSpeed * t;
}

osgClouds::SolarPosition DemoScene::sunAt(double t) const
{
    osgClouds::SolarTime st = _options.start;
    st.localHours = std::fmod(localHoursAt(t), 24.0);
    return osgClouds::solarPosition(st);
}

double DemoScene::getLightAgeDeg() const
{
    const osgClouds::LightVolume* light = _clouds->getTechnique()->getLight();
    if (!light)
        return 180.0;
    return std::acos(std::max(-1.0, std::min(1.0, light->getSunDirection() * _sun.direction))) * 180.0 / M_PI;
}

void DemoScene::update(double t, osg::Camera* camera, bool flyCamera, double frameMs, bool count)
{
    // The sun: paused keeps the time of day where it was, and goes on from there.
    if (_sunPaused && _lastT >= 0.0)
        _pauseOffset += t - _lastT;
    _lastT = t;
    const double hours =
        std::isfinite(_hoursOverride) ? _hoursOverride : std::fmod(localHoursAt(t - _pauseOffset), 24.0);
    osgClouds::SolarTime st = _options.start;
    st.localHours = hours;
    _localHours = hours;
    _sun = osgClouds::solarPosition(st);
    _clouds->setSunDirection(_sun.direction);
    osg::Vec3d sunColor, skyColor;
    osgClouds::sunAndSkyColors(_sun.elevationDeg, sunColor, skyColor);
    // Display units: the terrain and the sky are drawn so that a white Lambertian surface under
    // the sun is 1; the clouds' radiance is relative to the sun's irradiance (that surface's
    // radiance is 1 / pi), so their colours carry a factor pi.
    _clouds->setColors(sunColor * M_PI, skyColor * M_PI);
    _sunDir->set(osg::Vec3(_sun.direction));
    _sunColor->set(osg::Vec3(sunColor));
    _skyColor->set(osg::Vec3(skyColor));
    _hazeColor->set(osg::Vec3(skyColor * 0.85));
    _clouds->setHaze(_clouds->getHazeDensity(), skyColor * 0.85);

    if (camera)
    {
        if (flyCamera)
        {
            osg::Vec3d eye, center;
            flightAt(t, eye, center);
            camera->setViewMatrixAsLookAt(eye, center, osg::Vec3d(0.0, 0.0, 1.0));
        }
        const osg::Matrixd vp = camera->getViewMatrix() * camera->getProjectionMatrix();
        _invViewProj->set(osg::Matrixf(osg::Matrixd::inverse(vp)));
        osg::Vec3d eye, center, up;
        camera->getViewMatrixAsLookAt(eye, center, up);
        _eye->set(osg::Vec3(eye));
        // In-cloud rendering only while the eye is inside the volume.
        const osg::BoundingBoxd box = _clouds->getVolume()->getGrid().bounds();
        const bool inside = box.contains(eye);
        osgClouds::CloudEffects e = _clouds->getEffects();
        if (e.inCloud != inside)
        {
            e.inCloud = inside;
            _clouds->setEffects(e);
        }
        if (count)
        {
            if (_clouds->extinctionAt(eye) > 0.0)
                ++_counters.inCloudFrames;
            if (eye.z() < _layerBase)
                ++_counters.belowFrames;
            else if (eye.z() > _layerTop)
                ++_counters.aboveFrames;
            else
                ++_counters.insideLayerFrames;
        }
    }
    if (count)
    {
        ++_counters.frames;
        if (_clouds->isNight())
            ++_counters.nightFrames;
        if (_clouds->getTechnique()->hasLight())
            ++_counters.cloudsDrawnFrames;
    }
    const osgClouds::LightingEngine::Stats stats = _clouds->getLightingEngine()->getStats();
    if (stats.completed > _counters.lastCompleted)
    {
        _counters.relightMs.push_back(stats.lastMs);
        _counters.lastCompleted = stats.completed;
    }

    if (_hudText.valid())
    {
        const osgClouds::LightVolume* light = _clouds->getTechnique()->getLight();
        const double ageDeg = getLightAgeDeg();
        const int hh = int(hours), mm = int((hours - hh) * 60.0);
        char line[512];
        std::snprintf(line, sizeof(line),
                      "frame %.1f ms   relight %.0f ms   light %s\n"
                      "mode %s   shadows %s   haze %s   in-cloud %s\n"
                      "%02d:%02d local, sun %.1f deg az %.0f deg%s",
                      frameMs, stats.lastMs,
                      !light ? "computing..."
                             : (std::string("age ") + std::to_string(int(ageDeg * 10.0 + 0.5) / 10) + "." +
                                std::to_string(int(ageDeg * 10.0 + 0.5) % 10) + " deg")
                                   .c_str(),
                      _modeName.c_str(),
                      _shadowsOn
                          ? (_clouds->getNumActiveShadowReceivers() && !_clouds->isNight() ? "on" : "idle")
                          : "off",
                      _hazeOn ? "on" : "off", _clouds->getEffects().inCloud ? "on" : "off", hh, mm,
                      _sun.elevationDeg, _sun.azimuthDeg,
                      _clouds->isNight() ? "  (night: ambient only)" : (_sunPaused ? "  (paused)" : ""));
        _hudText->setText(line);
    }
}

} // namespace demo
