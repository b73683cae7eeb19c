from setuptools import find_packages, setup

package_name = 'ttbi_inspect'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['model/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='TTBI developers',
    maintainer_email='ttbi-dev@example.com',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'inspect_bags = ttbi_inspect.inspect_bags:main',
        'evaluate = ttbi_inspect.offline.evaluate:main',
        'inspect_node = ttbi_inspect.inspect_node:main',
        'build_model = ttbi_inspect.offline.build_model:main',
        'tune = ttbi_inspect.offline.tune:main',
        'response_table = ttbi_inspect.offline.response_table:main',
    ]},
)
