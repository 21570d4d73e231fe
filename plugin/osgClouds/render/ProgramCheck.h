// The check that the view pass's program runs (private to the node kit): a program that failed
// to compile or link (a broken override on OSG_FILE_PATH) is seen at its first draw, with its
// log, and nothing is drawn with it. And the box the view pass draws.
#ifndef OSGCLOUDS_PROGRAMCHECK_H
#define OSGCLOUDS_PROGRAMCHECK_H

#include <osgClouds/CloudTechnique>

#include <osg/Geometry>
#include <osg/Program>

#include <atomic>
#include <mutex>
#include <string>

namespace osgClouds
{

// What the view pass's program did in each context: a program that failed to compile or link
// (a broken override on OSG_FILE_PATH) is seen at its first draw, with its log.
struct CloudTechnique::ProgramStatus : public osg::Referenced
{
    std::mutex mutex;
    bool failed = false;
    std::string log;
};

namespace render
{
// Before drawing the box, asks whether the context's program (of the current defines) is in
// use; a failure is recorded once, with the shaders' and the linker's logs, for the next update
// to act on, and nothing is drawn.
class ProgramCheck : public osg::Drawable::DrawCallback
{
public:
    ProgramCheck(osg::Program* program, CloudTechnique::ProgramStatus* status)
        : _program(program), _status(status)
    {
    }

    void drawImplementation(osg::RenderInfo& renderInfo, const osg::Drawable* drawable) const override
    {
        // osg::Program::apply leaves the linked program of the current defines as the last
        // applied one, and none when it failed to link (falling back to fixed function).
        osg::State& state = *renderInfo.getState();
        if (!state.getLastAppliedProgramObject())
        {
            std::lock_guard<std::mutex> lock(_status->mutex);
            if (!_status->failed)
            {
                _status->failed = true;
                // Each shader's compiler output, then the linker's.
                for (unsigned int i = 0; i < _program->getNumShaders(); ++i)
                {
                    const osg::Shader* shader = _program->getShader(i);
                    osg::Shader::PerContextShader* pcs = shader->getPCS(state);
                    std::string log;
                    if (pcs && pcs->getInfoLog(log) && !log.empty())
                        _status->log += std::string(shader->getTypename()) + " shader " + shader->getName() +
                                        ":\n" + log + "\n";
                }
                std::string link;
                osg::Program::PerContextProgram* pcp = _program->getPCP(state);
                if (pcp && pcp->getInfoLog(link))
                    _status->log += "link: " + link;
            }
            return; // no draw with a broken program
        }
        drawable->drawImplementation(renderInfo);
    }

private:
    osg::ref_ptr<osg::Program> _program;
    osg::ref_ptr<CloudTechnique::ProgramStatus> _status;
};

// The back faces of the box [0, size]: outward faces wound counter-clockwise seen from outside,
// so CullFace(FRONT) leaves the far side of the box.
inline osg::ref_ptr<osg::Geometry> makeBox(const osg::Vec3d& size)
{
    osg::ref_ptr<osg::Vec3Array> v = new osg::Vec3Array;
    auto corner = [&](int i, int j, int k)
    { v->push_back(osg::Vec3(float(i * size.x()), float(j * size.y()), float(k * size.z()))); };
    const int quads[6][4][3] = {{{0, 0, 0}, {0, 0, 1}, {0, 1, 1}, {0, 1, 0}},  // -x
                                {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}, {1, 0, 1}},  // +x
                                {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}},  // -y
                                {{0, 1, 0}, {0, 1, 1}, {1, 1, 1}, {1, 1, 0}},  // +y
                                {{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}},  // -z
                                {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}}}; // +z
    for (const auto& quad : quads)
        for (const auto& c : quad)
            corner(c[0], c[1], c[2]);
    osg::ref_ptr<osg::Geometry> geometry = new osg::Geometry;
    geometry->setVertexArray(v.get());
    geometry->addPrimitiveSet(new osg::DrawArrays(GL_QUADS, 0, GLsizei(v->size())));
    // OSG's VertexArrayState skips re-pointing GL at a vertex array whose address and modified
    // count equal those of the array it last drew: a box made after another's was freed at the
    // same address (a node destroyed, a new one added) then drew from the freed one's buffer, and
    // showed nothing for good (about once in 40 runs of Stress.NodesAddedRemovedAndDestroyed-
    // WhileTheirLightingComputes). Each box's array gets a modified count no box had before.
    static std::atomic<unsigned int> boxSerial{1u << 20};
    v->setModifiedCount(boxSerial.fetch_add(1));
    geometry->setUseDisplayList(false);
    geometry->setUseVertexBufferObjects(true);
    return geometry;
}
} // namespace render

} // namespace osgClouds

#endif
